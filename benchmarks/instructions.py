"""Instructions per active step of the hexagonal scene, counted by Valgrind (load-independent).

    python -m benchmarks.instructions                    # the working tree against 9f10662
    python -m benchmarks.instructions --rev 9f10662 --rev . --variants base nonoise notopo

Wall time on the shared 2-core machine varies 3–4× from one session to the next; the count of
instructions executed does not.  For each tree (``.`` is the working tree; any other revision
is checked out into a temporary git worktree) and each variant, the built-in ``hex`` scene
(158 cells, ``protocol.t_pull = 2``, ``run.threads = 1``, the scene's ``exp`` integrator,
noise and T1s) makes 200 pulling and 100 active steps, then a run of 10 active steps and one of
10 + ``--steps``, in one process under ``valgrind --tool=callgrind`` counting only inside
Taichi's kernel launches (``--toggle-collect``) and dumping its counts between the runs (a
client request from a small C helper built with ``cc``); the difference of the two runs over
``--steps`` is the count per active step (the batch's set-up cancels; start-up and loading
the kernels are outside both; counts of separate processes differ by millions of
instructions in loading alone).  Each tree gets an offline kernel cache of its own, warmed by
one run without Valgrind first.  No T1 happens in these steps.

Writes ``benchmarks/results/instructions.json`` (per tree and variant: instructions per step,
the revision; rows of other commits and variants already there are kept, :func:`merge`) and
prints a table with the ratio of each tree to the first.  Needs ``valgrind``
and its ``valgrind/callgrind.h`` (Debian: ``apt-get install valgrind``) and a C compiler;
≈ 5 min per tree and variant here.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULT = ROOT / "benchmarks" / "results" / "instructions.json"

#: Scene overrides of each variant (on top of the fixed ones of :func:`_child`).
VARIANTS = {
    "base": {},
    "nonoise": {"model.noise": 0.0},
    "notopo": {"run.topology": False},
    "nocorner": {"model.min_corner": 0.0},
    "euler": {"run.integrator": "euler"},
    "euler_nonoise": {"run.integrator": "euler", "model.noise": 0.0},
}
FIRST = 10  # active steps of the short run, after the 300 of the warm-up


HELPER = r"""
#include <valgrind/callgrind.h>
void dump(const char *name) { CALLGRIND_DUMP_STATS_AT(name); }
"""


def _child(variant: str, steps: int, helper: str | None) -> None:
    """Run the hex scene as described above (in the tree on ``PYTHONPATH``); with ``helper``
    (the C helper's path) dump callgrind's counts after the warm-up and after each run."""
    import ctypes

    from t1taichi.scenes import load_scene

    dump = ctypes.CDLL(helper).dump if helper else (lambda name: None)
    scene = load_scene("hex", {"protocol.t_pull": 2.0, "run.arch": "cpu", "run.threads": 1,
                               **VARIANTS[variant]})
    sim = scene.simulation()
    sim.run(steps=200)
    sim.set_phase(2)
    sim.run(steps=100)
    dump(b"warm")
    sim.run(steps=FIRST)
    dump(b"short")
    sim.run(steps=FIRST + steps)
    dump(b"long")
    sim.close()


def _child_cmd(variant: str, steps: int, helper: str | None = None) -> list[str]:
    """This file as a script (not ``-m``: the current directory would come first on the path
    and shadow the tree's t1taichi)."""
    return [sys.executable, str(Path(__file__).resolve()), "--child", variant, str(steps),
            helper or ""]


def _count(tree: Path, cache: Path, variant: str, steps: int, helper: str) -> float:
    """Instructions per active step inside kernel launches, from one child under callgrind."""
    env = {**os.environ, "PYTHONPATH": str(tree), "TI_OFFLINE_CACHE_FILE_PATH": str(cache)}
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["valgrind", "--tool=callgrind", "--collect-atstart=no",
               "--toggle-collect=taichi::lang::Program::launch_kernel*",
               f"--callgrind-out-file={tmp}/cg.out", *_child_cmd(variant, steps, helper)]
        out = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True)
        counts = {}
        for dump in Path(tmp).glob("cg.out.*"):
            text = dump.read_text(errors="replace")
            name = re.search(r"^desc: Trigger: Client Request: (\S+)", text, re.M)
            total = re.search(r"^(?:summary|totals): (\d+)", text, re.M)
            if name and total:
                counts[name.group(1)] = int(total.group(1))
    if out.returncode != 0 or not {"short", "long"} <= counts.keys():
        raise RuntimeError(f"callgrind run of {tree} ({variant}) failed:\n" + out.stderr[-2000:])
    return (counts["long"] - counts["short"]) / steps


def merge(path: Path, rows: list[dict], steps: int) -> dict:
    """The result file's content with ``rows`` in place of earlier rows of the same commit and
    variant (the others kept: invocations run side by side, or trees counted on other days;
    counts do not depend on the load).  Earlier rows counted over another number of steps
    are dropped."""
    old = json.loads(path.read_text()) if path.exists() else {}
    new = {(r["commit"], r["variant"]) for r in rows}
    kept = [r for r in old.get("rows", []) if (r["commit"], r["variant"]) not in new] \
        if old.get("steps") == steps else []
    return {"steps": steps, "rows": kept + rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.instructions",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--rev", action="append", default=None,
                    help="a tree to count, repeatable ('.': the working tree; default: "
                         "9f10662 and .)")
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=["base"])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--child", nargs=3, metavar=("VARIANT", "STEPS", "HELPER"),
                    help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child[0], int(args.child[1]), args.child[2] or None)
        return 0
    from benchmarks.machine import checkout  # (the parent only: a child runs as a script)

    if shutil.which("valgrind") is None or shutil.which("cc") is None:
        print("needs valgrind and a C compiler on the PATH (Debian: apt-get install valgrind "
              "gcc)", file=sys.stderr)
        return 2
    revs = args.rev or ["9f10662", "."]
    rows = []
    with tempfile.TemporaryDirectory(prefix="t1taichi_instr_") as tmp_name:
        tmp = Path(tmp_name)
        (tmp / "dump.c").write_text(HELPER)
        helper = str(tmp / "libdump.so")
        built = subprocess.run(["cc", "-shared", "-fPIC", "-O2", "-o", helper,
                                str(tmp / "dump.c")], capture_output=True, text=True)
        if built.returncode != 0:
            print(f"cannot build the callgrind helper (valgrind/callgrind.h missing?):\n"
                  f"{built.stderr}", file=sys.stderr)
            return 2
        try:
            for rev in revs:
                tree, commit = checkout(ROOT, rev, tmp)
                cache = tmp / f"cache_{len(rows)}"
                for variant in args.variants:
                    env = {**os.environ, "PYTHONPATH": str(tree),
                           "TI_OFFLINE_CACHE_FILE_PATH": str(cache)}
                    subprocess.run(_child_cmd(variant, 0), env=env, cwd=tmp, check=True,
                                   capture_output=True)  # compiles into the tree's cache
                    rows.append({"rev": rev, "commit": commit, "variant": variant,
                                 "per_step": _count(tree, cache, variant, args.steps, helper)})
                    print(f"{commit:>16} {variant:>8}: {rows[-1]['per_step'] / 1e3:.1f} k "
                          "instructions per step", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "prune"], capture_output=True)
    first = {r["variant"]: r["per_step"] for r in rows if r["rev"] == revs[0]}
    print("| tree | variant | instructions per step | ratio to the first |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['commit']} | {r['variant']} | {r['per_step'] / 1e3:.1f} k | "
              f"{r['per_step'] / first[r['variant']]:.3f} |")
    RESULT.parent.mkdir(parents=True, exist_ok=True)
    RESULT.write_text(json.dumps(merge(RESULT, rows, args.steps), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
