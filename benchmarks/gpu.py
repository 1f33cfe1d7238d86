"""µs per step on a GPU: hexagonal patches of 10⁴–10⁶ cells, and packed ensembles.

Run on a machine with CUDA (``benchmarks/gpu.sh`` runs it for both precisions and the packed
copies, then the test suite on the GPU, within ≈ 10 minutes)::

    python -m benchmarks.gpu --precision f64            # sizes 10⁴, 10⁵, 10⁶ cells
    python -m benchmarks.gpu --precision f32
    python -m benchmarks.gpu --packed 32,256            # packed hexagonal scenes vs one lone

Every case runs the active phase (activity, viscoelasticity, noise and T1s on, the parallel
engine) of a hexagonal patch with the inclusion's parameters: warm-up steps (compilation),
then ``--steps`` steps timed to the end of the last kernel (a read of the step counter
synchronises).  A packed ensemble of K copies is timed against one lone copy; K lone runs one
after another would take K × that.  Results go to ``benchmarks/results/gpu_<precision>.json``
(sizes) and ``gpu_packed.json``.  One Taichi runtime per process: each precision runs in its
own process.  ``--arch cpu`` runs the same on the CPU (a check of the script, small sizes).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pickle
import tempfile
import time
from pathlib import Path

from benchmarks.machine import machine

RESULTS = Path(__file__).resolve().parent / "results"


def _hex_patch(n_cells: int):
    """A hexagonal patch of about ``n_cells`` cells (columns ≈ rows), cached in the temporary
    directory: building 10⁶ cells takes about a minute, and each precision runs in its own
    process."""
    from t1taichi.mesh import hexagonal_patch

    side = max(7, int(math.sqrt(n_cells)))
    side |= 1  # odd numbers of columns and rows keep the inclusion in the middle
    cache = Path(tempfile.gettempdir()) / f"t1taichi_gpu_hex_{side}.pkl"
    if cache.exists():
        with open(cache, "rb") as fh:
            return pickle.load(fh)
    tissue = hexagonal_patch(n_columns=side, n_rows=side)
    tmp = cache.with_suffix(f".{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        pickle.dump(tissue, fh)
    os.replace(tmp, cache)
    return tissue


def _simulation(tissue, arch, precision, copies=None):
    from t1taichi import ModelParams, Protocol, RunOptions, Simulation

    sim = Simulation(tissue, ModelParams(beta=0.8, f_pull=0.15), Protocol(),
                     RunOptions(arch=arch, precision=precision, seed=1, engine="parallel"),
                     copies=copies)
    sim.set_phase(2)
    return sim


def _time(sim, steps: int, warm: int) -> float:
    """µs per step after ``warm`` steps (the read of the step counter synchronises)."""
    from t1taichi.engine.state import STEP

    sim.run(steps=warm)
    int(sim.state.ctrl64[STEP])
    t0 = time.perf_counter()
    sim.run(steps=steps)
    int(sim.state.ctrl64[STEP])
    return (time.perf_counter() - t0) / steps * 1e6


def sizes(arch: str, precision: str, cells: list[int], steps: int, warm: int,
          on_row=lambda rows: None) -> list[dict]:
    """µs/step and µs per cell-step of each size (``on_row(rows)`` after each)."""
    rows = []
    for n in cells:
        t0 = time.perf_counter()
        tissue = _hex_patch(n)
        build = time.perf_counter() - t0
        sim = _simulation(tissue, arch, precision)
        us = _time(sim, steps, warm)
        s = sim.state
        rows.append({"cells": tissue.n_cells, "vertices": tissue.n_vertices,
                     "junctions": tissue.n_edges, "us_per_step": us,
                     "us_per_cell_step": us / tissue.n_cells, "mesh_build_s": build,
                     "capacity": [s.vcap, s.ecap, s.ccap]})
        print(f"{precision} {tissue.n_cells:>8} cells: {us:10.1f} µs/step, "
              f"{1e3 * us / tissue.n_cells:.2f} ns per cell-step", flush=True)
        sim.close()
        on_row(rows)
    return rows


def packed(arch: str, precision: str, copies: list[int], steps: int, warm: int,
           on_row=lambda rows: None) -> list[dict]:
    """Packed ensembles of K hexagonal scenes against one lone run of it (``on_row(rows)``
    after each)."""
    import numpy as np

    from t1taichi.mesh import hexagonal_patch
    from t1taichi.sweep.ensemble import pack

    base = hexagonal_patch()
    lone = _simulation(base, arch, precision)
    us_lone = _time(lone, steps, warm)
    lone.close()
    rows = []
    for k in copies:
        tissue, cell_copy, _ = pack([base] * k)
        sim = _simulation(tissue, arch, precision,
                          copies=(cell_copy, np.arange(1, k + 1, dtype=np.int32)))
        us = _time(sim, steps, warm)
        rows.append({"copies": k, "cells": tissue.n_cells, "us_per_step_packed": us,
                     "us_per_step_lone": us_lone, "sequential_over_packed": k * us_lone / us})
        print(f"{precision} {k:>4} packed copies: {us:9.1f} µs/step; {k} lone runs "
              f"{k * us_lone:9.1f} µs/step ({k * us_lone / us:.1f}× slower)", flush=True)
        sim.close()
        on_row(rows)
    return rows


def _ints(text: str) -> list[int]:
    return [int(float(v)) for v in text.split(",") if v.strip()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.gpu",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--arch", default="gpu", choices=("gpu", "cpu"))
    ap.add_argument("--precision", default="f64", choices=("f64", "f32"))
    ap.add_argument("--cells", default="1e4,1e5,1e6", help="sizes (comma-separated)")
    ap.add_argument("--packed", default=None, metavar="K,K",
                    help="time packed ensembles of K copies instead of the sizes")
    ap.add_argument("--steps", type=int, default=200, help="timed steps per case")
    ap.add_argument("--warm", type=int, default=20, help="warm-up steps (compilation)")
    ap.add_argument("--out", default=None, help="results JSON (default benchmarks/results/)")
    args = ap.parse_args(argv)
    name = "packed" if args.packed else args.precision
    out = Path(args.out) if args.out else RESULTS / f"gpu_{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)

    def write(rows):  # after every case: a run stopped by its time limit keeps what it did
        out.write_text(json.dumps({"arch": args.arch, "precision": args.precision,
                                   "steps": args.steps, "machine": machine(), "rows": rows,
                                   "date": time.strftime("%Y-%m-%d %H:%M")}, indent=1))

    if args.packed:
        packed(args.arch, args.precision, _ints(args.packed), args.steps, args.warm, write)
    else:
        sizes(args.arch, args.precision, _ints(args.cells), args.steps, args.warm, write)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
