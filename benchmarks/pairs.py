"""µs per active step of the hexagonal scene, tree against tree, both running at once.

    python -m benchmarks.pairs                           # 9f10662 against the working tree
    python -m benchmarks.pairs --rev 9f10662 --rev . --rounds 12 --variant nonoise
    python -m benchmarks.pairs --rev . --rev . --variant base --variant euler   # exp vs Euler

Wall time on the shared 2-core machine drifts 3–4× from one session to the next and by
tens of per cent within minutes, so two trees timed one after the other cannot be compared.
Here the two trees (``.`` is the working tree; any other revision is checked out into a
temporary git worktree) run **at the same time**, one process per tree, each pinned to its own
core (``os.sched_setaffinity``) and swapped between the cores every round: what slows the
machine down in a round slows both.  Each process runs the built-in ``hex`` scene (158 cells,
``protocol.t_pull = 2``, ``run.threads = 1``: the serial engine, the scene's ``exp``
integrator, noise and T1s, the overrides of ``--variant`` as in :mod:`benchmarks.instructions`),
200 pulling and 100 active steps, then ``--chunks`` timed runs of ``--steps`` active steps;
its µs/step is the median of its chunks (no T1 happens in these steps).  The ratio of a round
is second tree ÷ first tree; the result is the median of the rounds' ratios with their range.
A second ``--variant`` gives the second tree other overrides (the same tree twice then compares
two variants of one tree, e.g. the ``exp`` integrator against Euler).
Each tree gets an offline kernel cache of its own, warmed by one run first.  Needs 2 cores
that nothing else uses much: another busy process takes a core from one tree only.

Writes ``benchmarks/results/pairs.json``: one entry per comparison (commits and variants),
replacing an earlier entry of the same comparison (per round: each tree's µs/step and the core
it ran on; the median ratio, the load average before and after), and prints the table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULT = ROOT / "benchmarks" / "results" / "pairs.json"


def _child(overrides: dict, steps: int, chunks: int) -> None:
    """Run the hex scene as described above (the tree on ``PYTHONPATH``, scene
    ``overrides``) and print the µs/step of each timed chunk, one JSON list on the last
    line."""
    from t1taichi.scenes import load_scene

    scene = load_scene("hex", {"protocol.t_pull": 2.0, "run.arch": "cpu", "run.threads": 1,
                               **overrides})
    sim = scene.simulation()
    sim.run(steps=200)
    sim.set_phase(2)
    sim.run(steps=100)
    out = []
    for _ in range(chunks):
        t0 = time.perf_counter()
        sim.run(steps=steps)
        out.append((time.perf_counter() - t0) / steps * 1e6)
    sim.close()
    print(json.dumps(out))


def _spawn(tree: Path, cache: Path, core: int | None, overrides: dict, steps: int,
           chunks: int):
    env = {**os.environ, "PYTHONPATH": str(tree), "TI_OFFLINE_CACHE_FILE_PATH": str(cache),
           "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", json.dumps(overrides),
           str(steps), str(chunks)]
    pre = (lambda: os.sched_setaffinity(0, {core})) if core is not None else None
    return subprocess.Popen(cmd, env=env, cwd=tempfile.gettempdir(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=pre)


def _result(proc) -> float:
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError("a timed run failed:\n" + err[-2000:])
    return statistics.median(json.loads(out.strip().splitlines()[-1]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.pairs",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--rev", action="append", default=None,
                    help="the two trees, first the reference ('.': the working tree; default: "
                         "9f10662 and .)")
    ap.add_argument("--variant", action="append", default=None,
                    help="scene overrides, as benchmarks.instructions' variants (default "
                         "base); a second one is the second tree's")
    ap.add_argument("--rounds", type=int, default=10, help="even: each tree as often per core")
    ap.add_argument("--steps", type=int, default=4000, help="active steps per timed chunk")
    ap.add_argument("--chunks", type=int, default=3)
    ap.add_argument("--child", nargs=3, metavar=("OVERRIDES", "STEPS", "CHUNKS"),
                    help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(json.loads(args.child[0]), int(args.child[1]), int(args.child[2]))
        return 0
    from benchmarks.instructions import VARIANTS
    from benchmarks.machine import checkout, machine

    variants = args.variant or ["base"]
    if len(variants) == 1:
        variants = variants * 2
    if len(variants) != 2:
        ap.error(f"--variant: give one or two, got {len(variants)}")
    for v in variants:
        if v not in VARIANTS:
            ap.error(f"--variant {v!r}: choose from {', '.join(VARIANTS)}")
    overrides = [VARIANTS[v] for v in variants]
    revs = args.rev or ["9f10662", "."]
    if len(revs) != 2:
        ap.error(f"--rev: give exactly two trees, got {len(revs)}")
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        print("needs 2 cores to run the two trees at once", file=sys.stderr)
        return 2
    rounds = []
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="t1taichi_pairs_") as tmp_name:
        tmp = Path(tmp_name)
        try:
            trees = [checkout(ROOT, rev, tmp) for rev in revs]
            caches = [tmp / f"cache_{i}" for i in range(2)]
            # compile into each tree's cache
            for (tree, _), cache, over in zip(trees, caches, overrides, strict=True):
                _result(_spawn(tree, cache, None, over, 10, 1))
            for r in range(args.rounds):
                pin = cores[:2] if r % 2 == 0 else cores[1::-1]
                procs = [_spawn(tree, cache, core, over, args.steps, args.chunks)
                         for (tree, _), cache, core, over
                         in zip(trees, caches, pin, overrides, strict=True)]
                us = [_result(p) for p in procs]
                rounds.append({"us_per_step": us, "cores": pin, "ratio": us[1] / us[0]})
                print(f"round {r + 1}: {us[0]:.1f} / {us[1]:.1f} µs/step (cores {pin}), "
                      f"ratio {us[1] / us[0]:.3f}", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "prune"], capture_output=True)
    ratios = [r["ratio"] for r in rounds]
    result = {"machine": machine(), "load_before": load0, "load_after": os.getloadavg()[0],
              "steps": args.steps, "chunks": args.chunks,
              "trees": [{"rev": rev, "commit": c, "variant": v}
                        for rev, (_, c), v in zip(revs, trees, variants, strict=True)],
              "rounds": rounds, "ratio_median": statistics.median(ratios),
              "ratio_range": [min(ratios), max(ratios)],
              "us_median": [statistics.median(r["us_per_step"][i] for r in rounds)
                            for i in range(2)]}
    _store(result)
    a, b = (f"{t['commit']} {t['variant']}" for t in result["trees"])
    print(f"| {a} µs/step | {b} µs/step | ratio, median [range] of {len(rounds)} rounds |")
    print("|---|---|---|")
    print(f"| {result['us_median'][0]:.1f} | {result['us_median'][1]:.1f} | "
          f"{result['ratio_median']:.3f} [{min(ratios):.3f}, {max(ratios):.3f}] |")
    return 0


def _key(result: dict) -> list:
    return [[t["commit"], t["variant"]] for t in result["trees"]]


def _store(result: dict) -> None:
    """Add ``result`` to ``pairs.json`` (a list of comparisons), replacing the same
    comparison; a file of the older one-result layout becomes the list's first entry."""
    entries = []
    if RESULT.exists():
        old = json.loads(RESULT.read_text())
        entries = old if isinstance(old, list) else [old]
        for e in entries:
            for t in e["trees"]:
                t.setdefault("variant", e.get("variant", "base"))
            e.pop("variant", None)
    entries = [e for e in entries if _key(e) != _key(result)] + [result]
    RESULT.parent.mkdir(parents=True, exist_ok=True)
    RESULT.write_text(json.dumps(entries, indent=1))


if __name__ == "__main__":
    raise SystemExit(main())
