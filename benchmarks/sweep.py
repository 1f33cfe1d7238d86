"""Sweep throughput (points per minute) with 1 and 2 local workers, side by side.

Run from the repository root::

    python -m benchmarks.sweep               # the tiny demo sweep, 2 repeats
    python -m benchmarks.sweep --long        # also with a 10x longer active phase

Each configuration runs ``demos/sweeps/tiny.toml`` (8 points, 7 x 7 hexagonal inclusion,
4000 steps a point) from scratch into a temporary directory with :func:`run_sweep`, so the
time includes starting the worker processes and Taichi's start-up and kernel compilation in
each; one untimed run of each configuration first fills Taichi's offline cache, so the
numbers are those of a warm cache.  Reported per configuration (best of the repeats by wall
time): wall time, points per minute, the median in-worker time of a point that is not its
worker's first (the steady state: the engine's state pool reuses the compiled kernels), and
the mean time of the workers' first points (start-up).  Writes
``benchmarks/results/sweep.json`` and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.machine import machine
from t1taichi.sweep import load_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "demos" / "sweeps" / "tiny.toml"
OUT = ROOT / "benchmarks" / "results" / "sweep.json"


def load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def one_run(spec, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_sweep(spec, workers=workers, out_dir=Path(tmp) / "out", resume=False,
                        progress=False)
        wall = time.perf_counter() - t0
    first, later = [], []
    for w in {r["worker"] for r in res.rows}:
        mine = sorted((r for r in res.rows if r["worker"] == w), key=lambda r: r["started_at"])
        first.append(mine[0]["wall_time_s"])
        later += [r["wall_time_s"] for r in mine[1:]]
    return {"wall_s": wall, "points": res.n_points, "failed": res.n_failed,
            "points_per_min": 60.0 * res.n_points / wall,
            "point_s_median": statistics.median(later) if later else None,
            "first_point_s_mean": statistics.fmean(first)}


def bench(spec, label: str, repeats: int) -> list[dict]:
    rows = []
    for workers in (1, 2):
        runs = [one_run(spec, workers) for _ in range(repeats)]
        best = min(runs, key=lambda r: r["wall_s"])
        best.update(sweep=label, workers=workers,
                    wall_s_all=[round(r["wall_s"], 3) for r in runs])
        rows.append(best)
        print(f"  {label:>5} workers={workers}: {best['wall_s']:.1f} s, "
              f"{best['points_per_min']:.0f} points/min", flush=True)
    return rows


def table(rows) -> str:
    out = ["| sweep | workers | wall (s) | points/min | point, not a worker's first "
           "(s, median) | worker's first point (s, mean) |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        med = "–" if r["point_s_median"] is None else f"{r['point_s_median']:.3f}"
        out.append(f"| {r['sweep']} | {r['workers']} | {r['wall_s']:.1f} | "
                   f"{r['points_per_min']:.0f} | {med} | {r['first_point_s_mean']:.1f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--long", action="store_true",
                    help="also the tiny sweep with t_active = 200 t* (22 000 steps a point)")
    args = ap.parse_args(argv)
    spec = load_sweep(SWEEP)
    sweeps = [("tiny", spec)]
    if args.long:
        fixed = dict(spec.fixed, **{"protocol.t_active": 200.0})
        sweeps.append(("long", dataclasses.replace(spec, name="tiny_long", fixed=fixed)))
    print(f"{spec.n_points} points per sweep; warming Taichi's offline cache ...", flush=True)
    for _, s in sweeps:
        for workers in (1, 2):
            one_run(s, workers)
    info = {"machine": machine(), "load_before": load(), "sweep": str(SWEEP.relative_to(ROOT)),
            "n_points": spec.n_points}
    rows = []
    for label, s in sweeps:
        rows += bench(s, label, args.repeats)
    info["load_after"] = load()
    info["results"] = rows
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(info, indent=2) + "\n")
    print()
    print(table(rows))
    print(f"\nmachine: {info['machine']['cpu']}, {info['machine']['cores']} cores; load average "
          f"{info['load_before']} before, {info['load_after']} after; wrote "
          f"{OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
