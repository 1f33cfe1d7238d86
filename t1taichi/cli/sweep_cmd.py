"""``t1taichi sweep SWEEP.toml``: run a parameter sweep into a tidy results table (SPEC §8)."""

import sys

from t1taichi.errors import InputError

_SHOW_FAILED = 5


def add_parser(sub):
    p = sub.add_parser("sweep", help="run a parameter sweep (grid x seeds) into a results table",
                       description="Run every point of a sweep file (docs/SWEEPS.md) on local "
                       "worker processes or a Dask cluster, appending one row per finished "
                       "point to OUT/points.jsonl and writing OUT/results.csv. An interrupted "
                       "sweep resumes where it stopped; a failed point is recorded and does "
                       "not stop the others (exit status 1 if any point failed).")
    p.add_argument("sweep", help="sweep file (.toml)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: "
                   "the CPU count; 0: run in this process)")
    p.add_argument("--threads", type=int, metavar="N", help="Taichi CPU threads per local "
                   "worker (default: CPUs / workers)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster of this "
                   "scheduler (e.g. tcp://host:8786) instead of local workers")
    p.add_argument("-o", "--output", metavar="DIR", help="output directory (default: "
                   "out/sweeps/<name>)")
    p.add_argument("--no-resume", action="store_true", help="start over: discard the rows of "
                   "an earlier run in the output directory")
    p.add_argument("--retry-failed", action="store_true", help="also run again the points "
                   "recorded as failed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from t1taichi.sweep import load_sweep

    spec = load_sweep(args.sweep)
    common = dict(out_dir=args.output, resume=not args.no_resume, progress=not args.quiet,
                  retry_failed=args.retry_failed)
    if args.scheduler is not None:
        if args.workers is not None or args.threads is not None:
            raise InputError("--workers and --threads are for local workers; with --scheduler "
                             "the cluster's workers run the points")
        from t1taichi.sweep.dask import run_sweep_dask

        result = run_sweep_dask(spec, args.scheduler, **common)
    else:
        if args.workers is not None and args.workers < 0:
            raise InputError(f"--workers {args.workers}: expected a number >= 0")
        if args.threads is not None and args.threads < 1:
            raise InputError(f"--threads {args.threads}: expected a number >= 1")
        from t1taichi.sweep import run_sweep

        result = run_sweep(spec, workers=args.workers, threads=args.threads, **common)
    reused = f", {result.n_reused} from an earlier run" if result.n_reused else ""
    print(f"{spec.name}: {result.n_points} points ({result.n_ok} ok, {result.n_failed} failed"
          f"{reused}) in {result.wall_time_s:.1f} s -> {result.table}")
    failed = result.failed
    for row in failed[:_SHOW_FAILED]:
        print(f"  failed {row['point_id']}: {row.get('error')}", file=sys.stderr)
    if len(failed) > _SHOW_FAILED:
        print(f"  ... and {len(failed) - _SHOW_FAILED} more (column 'error' of the table)",
              file=sys.stderr)
    return 1 if failed or result.n_ok + result.n_failed < result.n_points else 0
