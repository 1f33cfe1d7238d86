"""Run benchmarks by name, each in its own process.

Run from the repository root::

    python -m benchmarks                           # list them, one line each
    python -m benchmarks step topology             # run these, in this order
    python -m benchmarks --quick step frames       # --quick to those that have it
    python -m benchmarks large -- --cells 1000     # ARGS after -- go to each one named
    python -m benchmarks all                       # those of docs/PERFORMANCE.md, then report

Each benchmark runs as ``python -m MODULE [ARGS]`` in a fresh process (every benchmark
initialises Taichi, once per process), in the working directory and environment of this one;
the first that fails stops the run with its exit status.  ``all`` runs the benchmarks whose
results docs/PERFORMANCE.md shows, then :mod:`benchmarks.report`; the others (``mesh``,
``random_runs``, ``random_onset``, ``accuracy``, ``gpu``, ``instructions``, ``pairs``) feed
other pages, need a GPU, Valgrind or two idle cores, and are run by name.
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
from dataclasses import dataclass


@dataclass(frozen=True)
class Benchmark:
    """One runnable module of the package.

    ``quick``: it has a ``--quick`` option; ``in_all``: ``all`` runs it (its results are in
    docs/PERFORMANCE.md).
    """

    name: str
    module: str
    summary: str
    quick: bool = False
    in_all: bool = False


#: In the order ``all`` runs them (that of docs/PERFORMANCE.md); ``report`` last.
BENCHMARKS = (
    Benchmark("step", "benchmarks.step",
              "µs per step of the engines against the NumPy step, 158 to 10⁵ cells",
              quick=True, in_all=True),
    Benchmark("frames", "benchmarks.frames",
              "cost of an HDF5 frame at 158 to 10⁴ cells and of recording the main job",
              quick=True, in_all=True),
    Benchmark("topology", "benchmarks.topology",
              "µs per step with T1s on the device, through the host, and off", in_all=True),
    Benchmark("render", "benchmarks.render",
              "frames per second of a 1024² MP4, per render backend", in_all=True),
    Benchmark("main_job", "benchmarks.main_job",
              "README command 1 end to end, without and with its movie", in_all=True),
    Benchmark("sweep", "benchmarks.sweep",
              "sweep points per minute with 1 and 2 local workers", in_all=True),
    Benchmark("ensemble", "benchmarks.ensemble",
              "a packed ensemble of K scenes against K lone runs", in_all=True),
    Benchmark("large", "benchmarks.large",
              "generate, run and record random patches of 10³ to 10⁵ cells", in_all=True),
    Benchmark("mesh", "benchmarks.mesh",
              "seconds to build the random CVT patch at 600 to 10⁵ cells", quick=True),
    Benchmark("random_runs", "benchmarks.random_runs",
              "random patches run to the end on a valid mesh (a grid, 8 seeds; long)"),
    Benchmark("random_onset", "benchmarks.random_onset",
              "onset, net T1s and convergence-extension of random_runs' trajectories"),
    Benchmark("accuracy", "benchmarks.accuracy.run",
              "error against run time of the integrators; writes docs/ACCURACY.md",
              quick=True),
    Benchmark("gpu", "benchmarks.gpu",
              "µs per step on a CUDA GPU, 10⁴ to 10⁶ cells and packed ensembles "
              "(benchmarks/gpu.sh)"),
    Benchmark("instructions", "benchmarks.instructions",
              "instructions per active step of the hexagonal scene (Valgrind), tree against "
              "tree"),
    Benchmark("pairs", "benchmarks.pairs",
              "µs per active step of the hexagonal scene, tree against tree, run at once on "
              "two pinned cores"),
    Benchmark("report", "benchmarks.report",
              "docs/PERFORMANCE.md from benchmarks/results/*.json (runs nothing)"),
)
BY_NAME = {b.name: b for b in BENCHMARKS}
ALL = "all"


def _all() -> list[Benchmark]:
    return [b for b in BENCHMARKS if b.in_all] + [BY_NAME["report"]]


def listing() -> str:
    """One line per name ``python -m benchmarks`` accepts."""
    width = max(len(name) for name in [*BY_NAME, ALL])
    lines = []
    for b in BENCHMARKS:
        lines.append(f"  {b.name:<{width}}  {b.summary}" + (" [--quick]" if b.quick else ""))
    lines.append(f"  {ALL:<{width}}  " + ", ".join(b.name for b in _all()[:-1])
                 + ", then report")
    return "\n".join(lines)


def commands(names: list[str], quick: bool = False,
             args: list[str] | None = None) -> list[tuple[Benchmark, list[str]]]:
    """The benchmarks ``names`` stand for (``all`` expanded, each once, in order) and the
    command line of each: ``--quick`` where it has one, then ``args``."""
    chosen: list[Benchmark] = []
    for name in names:
        for b in _all() if name == ALL else [BY_NAME[name]]:
            if b not in chosen:
                chosen.append(b)
    return [(b, [sys.executable, "-m", b.module, *(["--quick"] if quick and b.quick else []),
                 *(args or [])]) for b in chosen]


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args_after = []
    if "--" in argv:
        cut = argv.index("--")
        argv, args_after = argv[:cut], argv[cut + 1:]
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks", description=__doc__.splitlines()[0],
        usage="%(prog)s [--quick] [NAME ...] [-- ARGS]",
        epilog="names:\n" + listing(), formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("names", nargs="*", metavar="NAME",
                    help="benchmarks to run, in this order (none: list them)")
    ap.add_argument("--quick", action="store_true",
                    help="pass --quick to those that have it ("
                    + ", ".join(b.name for b in BENCHMARKS if b.quick) + "); the others run "
                    "in full")
    opts = ap.parse_intermixed_args(argv)
    if not opts.names:
        if opts.quick or args_after:
            ap.error("name the benchmarks to run")
        print(listing())
        return 0
    unknown = [n for n in opts.names if n != ALL and n not in BY_NAME]
    if unknown:
        ap.error(f"unknown benchmark{'s' * (len(unknown) > 1)} {', '.join(map(repr, unknown))}; "
                 "accepted names: "
                 + ", ".join([*BY_NAME, ALL]))
    if ALL in opts.names and args_after:
        ap.error("ARGS after -- go to each benchmark named, and those of 'all' take different "
                 "options: name the benchmarks, or use --quick")
    for b, cmd in commands(opts.names, opts.quick, args_after):
        full = opts.quick and not b.quick and b.name != "report"
        note = "   # no --quick: full run" if full else ""
        print(f"$ {shlex.join(cmd)}{note}", flush=True)
        status = subprocess.run(cmd).returncode
        if status:
            print(f"python -m benchmarks: {b.name} failed (exit status {status}); stopped",
                  file=sys.stderr)
            return status
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
