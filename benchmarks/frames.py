"""Cost of recording: one HDF5 frame at 158, 10³ and 10⁴ cells, and the main job with frames.

    python -m benchmarks.frames [--quick]

Frame cost: a hexagonal patch in the active phase advances 10 steps between frames; each
``Recorder`` call (the snapshot from the device, the frame's arrays placed in the buffer, and
the commits that fall in it) is timed alone, and the final ``close`` (the last commit) is added
to the mean.  Three recorders side by side, in interleaved frames: as shipped (frames buffered,
committed at most 1 s apart, compression "auto"), ``commit_interval=0`` (every frame committed
before the call returns) and ``compression="gzip"`` (floats compressed too).  The snapshot
alone is timed as well.

Main job: README command 1's scene (``demos/scenes/fig2_authors.toml``, 9×10⁴ steps, a frame
every 100 steps: 901 frames) run to its end without observers and with the recorder, in one
process, alternating; ``Simulation.wall_time`` (the stepping loop, frames included) of each.
Writes ``benchmarks/results/frames.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.machine import machine
from t1taichi import ModelParams, RunOptions, Simulation
from t1taichi.io import Recorder
from t1taichi.mesh import hexagonal_patch
from t1taichi.scenes import load_scene

ROOT = Path(__file__).resolve().parents[1]

SIZES = {158: (15, 11), 1000: (35, 29), 10000: (111, 91)}
STEPS_BETWEEN = 10


def frame_cost(columns: int, rows: int, n_frames: int, out: Path) -> dict:
    """Per-call cost of three recorders (as shipped, committing every frame, gzip), interleaved."""
    sim = Simulation(hexagonal_patch(columns, rows), ModelParams(beta=0.8, f_pull=0.15),
                     options=RunOptions(arch="cpu", seed=1))
    sim.set_phase(2)
    sim.run(steps=20)                                    # compile
    sim.snapshot()
    recorders = {"buffered": Recorder(out / f"b{columns}.h5", every=STEPS_BETWEEN),
                 "every_frame": Recorder(out / f"e{columns}.h5", every=STEPS_BETWEEN,
                                         commit_interval=0.0),
                 "gzip": Recorder(out / f"g{columns}.h5", every=STEPS_BETWEEN,
                                  compression="gzip")}
    for rec in recorders.values():
        rec.start(sim)
    times = {name: [] for name in recorders}
    snap = []
    for _ in range(n_frames):
        sim.run(steps=STEPS_BETWEEN)
        for name, rec in recorders.items():
            t0 = time.perf_counter()
            rec(sim)
            times[name].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        sim.snapshot()
        snap.append(time.perf_counter() - t0)
    row = {"cells": sim.tissue.n_cells, "frames": n_frames,
           "snapshot_ms_median": statistics.median(snap) * 1e3}
    for name, rec in recorders.items():
        t0 = time.perf_counter()
        rec.close()
        close = time.perf_counter() - t0
        ms = sorted(t * 1e3 for t in times[name])
        row[name] = {"ms_median": statistics.median(ms),
                     "ms_mean": (sum(ms) + close * 1e3) / len(ms),
                     "ms_p90": ms[int(0.9 * (len(ms) - 1))], "ms_max": ms[-1],
                     "bytes_per_frame": os.path.getsize(rec.path) / (n_frames + 1)}
    sim.close()
    return row


def main_job(out: Path, repeats: int) -> dict:
    """fig2_authors to its end, without and with the recorder, alternating."""
    path = ROOT / "demos" / "scenes" / "fig2_authors.toml"
    walls = {"no_frames": [], "frames": []}
    warm = load_scene(path, overrides={"protocol.t_pull": 10.0, "protocol.t_active": 10.0})
    warm.simulation().run_protocol()                      # compile both phases' kernels
    for i in range(repeats):
        for label in walls:
            scene = load_scene(path)
            sim = scene.simulation()
            if label == "frames":
                with Recorder(out / f"job{i}.h5", every=scene.record.every) as rec:
                    sim.add_observer(rec)
                    sim.run_protocol()
                n_frames = rec.n_frames
            else:
                sim.run_protocol()
            walls[label].append(sim.wall_time)
            sim.close()
    best = {label: min(w) for label, w in walls.items()}
    return {"scene": "fig2_authors", "frames": n_frames, "wall_s": walls,
            "no_frames_s": best["no_frames"], "frames_s": best["frames"],
            "recording_overhead": best["frames"] / best["no_frames"] - 1.0}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames, one main job")
    args = parser.parse_args(argv)
    n_frames = {158: 300, 1000: 200, 10000: 60}
    if args.quick:
        n_frames = {k: max(10, v // 5) for k, v in n_frames.items()}
    result = {"machine": machine(), "load_before": os.getloadavg(), "rows": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for cells, (columns, rows) in SIZES.items():
            row = frame_cost(columns, rows, n_frames[cells], tmp)
            print(json.dumps(row), flush=True)
            result["rows"].append(row)
        result["main_job"] = main_job(tmp, repeats=1 if args.quick else 4)
        print(json.dumps(result["main_job"]), flush=True)
    result["load_after"] = os.getloadavg()
    out = ROOT / "benchmarks" / "results" / "frames.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
