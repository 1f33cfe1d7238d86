"""Error against run time of the three integrators (issue #8): the whole study in one command.

Run from the repository root::

    python3 -m benchmarks.accuracy.run                  # all cases, ~6-10 min on 2 cores
    python3 -m benchmarks.accuracy.run --cases a,b      # some cases (merged into the JSON)
    python3 -m benchmarks.accuracy.run --quick          # smoke run (~1-2 min), into a temp dir

Writes ``benchmarks/results/accuracy.json``, the figures ``docs/figures/accuracy_*.png`` and
``docs/ACCURACY.md`` (:mod:`benchmarks.accuracy.report`).  Cases:

a. the single junction (:mod:`.junction`) against scipy LSODA at rtol 1e-10;
b. the hexagonal inclusion without noise (:mod:`.hex_deterministic`), pull and active phases
   before the first T1, and the active phase in f32;
c. with noise (:mod:`.hex_noise`): strong error on fixed Brownian paths, weak error of mean
   myosin;
d. with T1s (:mod:`.hex_t1`): centroids, ε_tot, T1 sequences;
e. adaptive time steps against fixed ones (:mod:`.adaptive`);
t. the cost per step of each integrator, interleaved best-of-5 (:mod:`.timing`).

Taichi runs on the CPU with one thread (``RunOptions(threads=1)``): the development machine is
shared, so wall times are taken under contention and compared only within one run.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.accuracy import common
from benchmarks.machine import machine

DEFAULT_JSON = common.ROOT / "benchmarks" / "results" / "accuracy.json"
CASES = ("a", "b", "c", "d", "e", "t")


def _machine() -> dict:
    info = machine()
    import taichi

    info["taichi"] = ".".join(str(v) for v in taichi.__version__)
    info["numpy"] = __import__("numpy").__version__
    info["scipy"] = __import__("scipy").__version__
    return info


def _log(msg: str) -> None:
    print(msg, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="short horizons, few steps and paths (a smoke run)")
    ap.add_argument("--cases", default=",".join(CASES),
                    help="comma-separated subset of a,b,c,d,e,t (default: all)")
    ap.add_argument("--out", default=None,
                    help="results JSON (default: benchmarks/results/accuracy.json; with "
                         "--quick a file in a temporary directory)")
    ap.add_argument("--no-f32", action="store_true", help="skip the f32 runs of case (b)")
    ap.add_argument("--no-report", action="store_true",
                    help="do not regenerate the figures and docs/ACCURACY.md")
    args = ap.parse_args(argv)
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    bad = [c for c in cases if c not in CASES]
    if bad:
        ap.error(f"unknown case(s) {bad}: expected a subset of {','.join(CASES)}")
    if args.out:
        out = Path(args.out)
    elif args.quick:
        out = Path(tempfile.gettempdir()) / "t1taichi_accuracy_quick" / "accuracy.json"
    else:
        out = DEFAULT_JSON
    results = json.loads(out.read_text()) if out.exists() else {}
    if results.get("quick", args.quick) != args.quick:
        results = {}  # never mix quick and full cases in one file
    results.setdefault("cases", {})
    start = time.perf_counter()
    load_before = common.machine_load()
    timings = {}
    for case in cases:
        t0 = time.perf_counter()
        if case == "a":
            from benchmarks.accuracy import junction

            _log("case (a): single junction")
            dts = (0.32, 0.08, 0.02, 0.005) if args.quick else \
                (0.32, 0.16, 0.08, 0.04, 0.02, 0.01, 0.005, 0.0025, 0.00125)
            results["cases"]["a"] = junction.study(dts=dts)
        elif case == "b":
            from benchmarks.accuracy import hex_deterministic

            results["cases"]["b"] = hex_deterministic.study(quick=args.quick,
                                                            f32=not args.no_f32, log=_log)
        elif case == "e":
            from benchmarks.accuracy import adaptive

            results["cases"]["e"] = adaptive.study(quick=args.quick, log=_log)
        elif case == "t":
            from benchmarks.accuracy import timing

            _log("cost per step (interleaved)")
            results["cases"]["t"] = timing.per_step_costs(rounds=2 if args.quick else 5,
                                                          steps=500 if args.quick else 2000,
                                                          log=_log)
        if case in results["cases"]:
            timings[case] = time.perf_counter() - t0
            results["cases"][case]["study"] = {"wall_s": timings[case],
                                               "load_after": common.machine_load(),
                                               "date": time.strftime("%Y-%m-%d %H:%M"),
                                               "cpu": _machine().get("cpu")}
    if "c" in cases or "d" in cases:
        from benchmarks.accuracy import ensemble, hex_noise, hex_t1

        t0 = time.perf_counter()
        ladder = ensemble.ladder_runs(quick=args.quick, log=_log)
        if "c" in cases:
            results["cases"]["c"] = hex_noise.analyse(ladder)
        if "d" in cases:
            results["cases"]["d"] = hex_t1.analyse(ladder)
        timings["c+d"] = time.perf_counter() - t0
        for case in ("c", "d"):
            if case in cases:
                results["cases"][case]["study"] = {
                    "wall_s": timings["c+d"], "shared_runs": "c and d use the same runs",
                    "load_after": common.machine_load(), "date": time.strftime("%Y-%m-%d %H:%M"),
                    "cpu": _machine().get("cpu")}
    results.update(
        quick=args.quick, machine=_machine(), threads=common.threads(),
        python=platform.python_version(),
        command="nice -n 5 python3 -m benchmarks.accuracy.run" + (" --quick" if args.quick
                                                                  else ""),
        last_run={"cases": cases, "wall_s": time.perf_counter() - start, "per_case_s": timings,
                  "load_before": load_before, "load_after": common.machine_load(),
                  "date": time.strftime("%Y-%m-%d %H:%M")})
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1, default=_json_default))
    _log(f"wrote {out} ({time.perf_counter() - start:.0f} s)")
    if not args.no_report:
        from benchmarks.accuracy import report

        if args.quick:
            report.write(out, md=out.with_name("ACCURACY.md"), figdir=out.parent)
        else:
            report.write(out)
    return 0


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"{type(obj)} is not JSON serialisable")


if __name__ == "__main__":
    sys.exit(main())
