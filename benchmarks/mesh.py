"""Seconds to build the random CVT patch (``random_patch``) at 600, 10⁴ and 10⁵ cells.

Run from the repository root::

    python -m benchmarks.mesh            # 600 (Newton and Lloyd), 10^4, 10^5 cells
    python -m benchmarks.mesh --quick    # 600 (Newton and Lloyd) and 10^4 cells

Writes ``benchmarks/results/mesh.json``.  Every case runs in a fresh process (so the peak
resident memory it reports is its own) at the default tolerance, 5e-5 a, seed 0; the time
is that of the ``random_patch`` call alone (imports excluded), the best of ``--repeats``
runs for 600 cells and one run above.  The Lloyd iteration of the paper is timed at 600
cells beside the default Newton method for the ratio.  The load average is recorded with
each case: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from benchmarks.machine import machine

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, resource, sys, time
from t1taichi.mesh import random_patch
n, method = int(sys.argv[1]), sys.argv[2]
t0 = time.perf_counter()
t = random_patch(n, seed=0, method=method)
seconds = time.perf_counter() - t0
t.validate()
print(json.dumps({"cells": t.n_cells, "method": method, "seconds": seconds,
                  "iterations": t.lloyd_iterations, "max_shift": t.lloyd_shift,
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def run_case(n, method, repeats):
    best = None
    for _ in range(repeats):
        load = os.getloadavg()[0]
        proc = subprocess.run([sys.executable, "-c", _CHILD, str(n), method],
                              capture_output=True, text=True, cwd=ROOT,
                              env={**os.environ, "PYTHONPATH": str(ROOT)}, check=True)
        row = json.loads(proc.stdout.strip().splitlines()[-1])
        row["load_average"] = load
        if best is None or row["seconds"] < best["seconds"]:
            best = row
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the 10^5-cell case")
    ap.add_argument("--repeats", type=int, default=3, help="runs of the 600-cell cases")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "mesh.json"))
    args = ap.parse_args(argv)
    cases = [(600, "newton", args.repeats), (600, "lloyd", args.repeats), (10_000, "newton", 1)]
    if not args.quick:
        cases.append((100_000, "newton", 1))
    rows = []
    for n, method, repeats in cases:
        rows.append(run_case(n, method, repeats))
        print(json.dumps(rows[-1]), flush=True)
    by = {(r["cells"], r["method"]): r for r in rows}
    result = {"machine": machine(), "tol": 5e-5, "seed": 0, "rows": rows,
              "lloyd_over_newton_600": by[600, "lloyd"]["seconds"] / by[600, "newton"]["seconds"]}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2))
    print()
    print("| cells | method | s | iterations | final max shift (a) | peak RSS (MiB) | load |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['cells']} | {r['method']} | {r['seconds']:.2f} | {r['iterations']} | "
              f"{r['max_shift']:.1e} | {r['peak_rss_mib']:.0f} | {r['load_average']:.1f} |")
    print(f"\nLloyd / Newton at 600 cells: {result['lloyd_over_newton_600']:.1f}x")


if __name__ == "__main__":
    main()
