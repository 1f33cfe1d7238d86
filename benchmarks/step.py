"""µs per step of the Taichi engines against the vectorised NumPy step, side by side.

Run from the repository root::

    python -m benchmarks.step            # hex, 600, 10^4, 10^5 cells
    python -m benchmarks.step --quick    # hex and 600 cells only

Writes ``benchmarks/results/step.json`` (:mod:`benchmarks.report` turns it into
``docs/PERFORMANCE.md``).  Every scene runs phase 2 with activity, viscoelasticity, noise and
pulling on, T1s off and forward Euler, like the NumPy step it is compared with
(:mod:`benchmarks.topology` measures the T1 pass).  Timings are the best of several repeats
after a warm-up (compilation excluded); the NumPy baseline
(:class:`t1taichi.engine.reference.NumpyStepper`) runs the same step in the same process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.machine import machine
from t1taichi import ModelParams, RunOptions, Simulation
from t1taichi.engine import reference
from t1taichi.mesh import hexagonal_patch, random_patch

ROOT = Path(__file__).resolve().parents[1]


def time_sim(sim, steps, repeats):
    sim.run(steps=max(10, steps // 10))  # warm-up: compile, caches
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.run(steps=steps)
        best = min(best, time.perf_counter() - t0)
    return best / steps * 1e6


def time_numpy(tissue, sim, steps, repeats):
    ref = reference.NumpyStepper(tissue, sim.cell_params, sim.params, dt=sim.dt, seed=1)
    ref.step(2)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        ref.step(steps)
        best = min(best, time.perf_counter() - t0)
    return best / steps * 1e6


def shuffled_hex(n_cells, seed=0):
    """A hexagonal patch of about ``n_cells`` cells with its elements numbered at random, as
    a generator's numbering can be (docs/MESH.md "Numbering")."""
    from benchmarks.large import hex_dims
    from t1taichi.mesh import Renumbering, renumber

    t = hexagonal_patch(*hex_dims(n_cells))
    rng = np.random.default_rng(seed)
    return renumber(t, Renumbering(rng.permutation(t.n_cells), rng.permutation(t.n_vertices),
                                   rng.permutation(t.n_edges)))


def scenes(quick):
    # random patches up to 10^4 cells: near-centroidal tessellations (Newton to 1e-2 a, at
    # most 30 iterations), plenty for timing; at 10^5 and 10^6 cells, hexagonal patches
    # numbered at random: the random patches built in minutes there (method="tiles") keep a
    # few junctions of 10^-4 a, which cross at once with T1s off
    # hex: 6 × 10^4 steps = 600 t* in all; with T1s off its central junction would reach zero
    # length (the crossing guard) at ≈ 825 t*
    yield "hex (158 cells)", hexagonal_patch(), 10_000, 3000
    yield "random 600", random_patch(600, seed=0, tol=1e-2, max_iter=30), 5000, 300
    if not quick:
        # (converged: in the 30-step one a junction contracts to a crossing, T1s being off)
        yield "random 10^3", random_patch(1000, seed=0), 3000, 200
        yield "random 10^4", random_patch(10_000, seed=0, tol=1e-2, max_iter=30), 300, 30
        yield "hex 10^5, shuffled numbering", shuffled_hex(100_000), 30, 3
        yield "hex 10^6, shuffled numbering", shuffled_hex(1_000_000), 5, 1


def main(argv=None):
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "step.json"))
    args = ap.parse_args(argv)
    params = ModelParams(beta=0.8, f_pull=0.15)
    rows = []
    for name, tissue, steps, np_steps in scenes(args.quick):
        row = {"scene": name, "cells": tissue.n_cells}
        for engine in ("serial", "parallel"):
            # timing only: the unrelaxed random patches start with large forces, so the move
            # guard is off here
            # T1s off: the NumPy step has no topology pass either (benchmarks.topology
            # measures what T1 handling adds)
            sim = Simulation(tissue, params, options=RunOptions(arch="cpu", seed=1,
                                                                engine=engine, max_move=1e6,
                                                                topology=False,
                                                                integrator="euler"))
            sim.set_phase(2)
            row[f"{engine}_us"] = time_sim(sim, steps, args.repeats)
            if engine == "parallel" and sim.renumbering is not None:
                # the same in the generator's numbering (docs/MESH.md "Numbering")
                other = Simulation(tissue, params, options=RunOptions(
                    arch="cpu", seed=1, engine=engine, max_move=1e6, topology=False,
                    integrator="euler", layout="input"))
                other.set_phase(2)
                row["parallel_input_layout_us"] = time_sim(other, steps, args.repeats)
                other.close()
            if engine == "serial":
                sim.close()
        row["numpy_us"] = time_numpy(sim.tissue, sim, np_steps, max(1, args.repeats // 2))
        best = min(row["serial_us"], row["parallel_us"])
        row["speedup_vs_numpy"] = row["numpy_us"] / best
        row["cell_steps_per_s"] = tissue.n_cells / best * 1e6
        rows.append(row)
        print(json.dumps(row), flush=True)
    t0 = time.perf_counter()
    startup = subprocess.run(
        [sys.executable, "-c", "import time; t=time.perf_counter(); "
         "from t1taichi import Simulation, ModelParams, RunOptions; "
         "from t1taichi.mesh import hexagonal_patch; "
         "s=Simulation(hexagonal_patch(), ModelParams(), options=RunOptions(arch='cpu')); "
         "s.run(steps=1); print(time.perf_counter()-t)"],
        capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    startup_s = float(startup.stdout.strip().splitlines()[-1]) if startup.returncode == 0 \
        else None
    result = {"machine": machine(), "rows": rows, "startup_s_warm_cache": startup_s,
              "startup_wall_s": time.perf_counter() - t0}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2))
    print()
    print("| scene | cells | serial µs/step | parallel µs/step | NumPy µs/step | "
          "best vs NumPy | cell-steps/s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scene']} | {r['cells']} | {r['serial_us']:.1f} | {r['parallel_us']:.1f} "
              f"| {r['numpy_us']:.1f} | {r['speedup_vs_numpy']:.1f}× | "
              f"{r['cell_steps_per_s']:.3g} |")
    print(f"\nstartup (import + init + compile, warm cache, one step): {startup_s} s")


if __name__ == "__main__":
    main()
