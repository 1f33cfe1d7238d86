"""Packed ensemble of K hexagonal scenes against K lone runs, side by side (issue #7).

Run from the repository root::

    python -m benchmarks.ensemble              # K = 32, 5000 active steps each
    python -m benchmarks.ensemble --copies 8 --steps 500

Every configuration advances the same K realisations (seeds 1 … K) of the built-in
hexagonal scene (158 cells, β = 0.8, f_pull = 0.15, noise, T1s on) by the same number of
active-phase steps (dt = 0.01) from the same pulled state, compilation excluded (one untimed
warm-up run per configuration first):

- ``sequential``: K lone simulations one after another in this process (serial engine: one
  thread);
- ``packed serial``: one packed simulation, serial engine (one thread);
- ``packed parallel``: one packed simulation, parallel engine on all threads;
- ``2 processes``: two worker processes, each running K/2 copies packed (serial engine),
  started with ``spawn``: reported with their start-up, compilation and phase 1 included
  (the honest cost of using both cores this way for one ensemble) and stepping only.

Writes ``benchmarks/results/ensemble.json``; :mod:`benchmarks.report` puts the table into
``docs/PERFORMANCE.md``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time
from pathlib import Path

from benchmarks.machine import machine

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "ensemble.json"


def _scene(engine: str):
    from t1taichi.scenes import load_scene

    over = {"model.beta": 0.8, "model.f_pull": 0.15, "run.engine": engine,
            "protocol.t_pull": 20.0, "protocol.dt_pull": 0.01}
    return load_scene("hex", over)


def _pulled(sim):
    sim.run(steps=sim.protocol.n_pull_steps())
    sim.set_phase(2)


def run_sequential(seeds, steps, engine="serial"):
    """Wall time (s) of the lone runs one after another, stepping only."""
    from dataclasses import replace

    scene = _scene(engine)
    total = 0.0
    for s in seeds:
        sim = replace(scene, options=replace(scene.options, seed=s)).simulation()
        _pulled(sim)
        t0 = time.perf_counter()
        sim.run(steps=steps)
        total += time.perf_counter() - t0
        sim.close()
    return total


def run_packed(seeds, steps, engine="serial"):
    """Wall time (s) of one packed simulation of all ``seeds``, stepping only."""
    from t1taichi.sweep.ensemble import pack_scene

    scene = _scene(engine)
    sim = pack_scene(scene, seeds).simulation(scene)
    _pulled(sim)
    t0 = time.perf_counter()
    sim.run(steps=steps)
    wall = time.perf_counter() - t0
    n_events = len(sim.events.array)
    sim.close()
    return wall, n_events


def _worker(args):
    seeds, steps = args
    t0 = time.perf_counter()
    run_packed(seeds, 20)  # compile (a new process), as the timed rows had before
    stepping, _ = run_packed(seeds, steps)
    return time.perf_counter() - t0, stepping


def run_two_processes(seeds, steps):
    """Wall time (s) of two spawned processes with half of the copies packed in each,
    start-up, compilation and phase 1 included."""
    half = len(seeds) // 2
    ctx = mp.get_context("spawn")
    t0 = time.perf_counter()
    with ctx.Pool(2) as pool:
        inner = pool.map(_worker, [(seeds[:half], steps), (seeds[half:], steps)])
    return time.perf_counter() - t0, inner


def main(argv=None):
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--copies", type=int, default=32)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    seeds = list(range(1, args.copies + 1))
    load0 = os.getloadavg()
    # warm-up: compile every kernel variant once, at the timed sizes (a packed tissue of
    # another size is another device state, so its kernels would compile again)
    run_sequential(seeds[:1], 20)
    run_packed(seeds, 20)
    run_packed(seeds, 20, engine="parallel")
    seq = run_sequential(seeds, args.steps)
    packed, n_events = run_packed(seeds, args.steps)
    par, _ = run_packed(seeds, args.steps, engine="parallel")
    two, inner = run_two_processes(seeds, args.steps)
    cell_steps = 158 * args.copies * args.steps
    rows = [{"config": "sequential (1 thread)", "wall_s": seq},
            {"config": "packed, serial engine (1 thread)", "wall_s": packed},
            {"config": f"packed, parallel engine ({os.cpu_count()} threads)", "wall_s": par},
            {"config": "2 processes x K/2 packed (start-up included)", "wall_s": two,
             "worker_total_s": [w[0] for w in inner],
             "worker_stepping_s": [w[1] for w in inner]},
            {"config": "2 processes x K/2 packed (stepping only, slower worker)",
             "wall_s": max(w[1] for w in inner)}]
    for r in rows:
        r["speedup_vs_sequential"] = seq / r["wall_s"]
        r["cell_steps_per_s"] = cell_steps / r["wall_s"]
    res = {"machine": machine(), "load_before": load0, "load_after": os.getloadavg(),
           "copies": args.copies, "steps": args.steps, "cells_per_copy": 158,
           "events_packed": n_events, "rows": rows}
    Path(args.out).write_text(json.dumps(res, indent=1))
    print("| configuration | wall s | vs sequential |\n|---|---|---|")
    for r in rows:
        print(f"| {r['config']} | {r['wall_s']:.2f} | {r['speedup_vs_sequential']:.2f}× |")


if __name__ == "__main__":
    main()
