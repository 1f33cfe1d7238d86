"""README command 1 end to end: the main job with and without its movie.

    python -m benchmarks.main_job [--repeats N]

Runs ``python -m t1taichi run demos/scenes/fig2_authors.toml`` as the README does (HDF5
trajectory of 901 frames and the summary figure), in a fresh process each time, without and
with ``--movie``, alternating ``--repeats`` times after one untimed warm-up run (which fills
Taichi's offline cache, as a user's first run does).  Reports the wall time of each process,
the stepping alone (the run's own ``wall_time_s``) and the ratio of the medians.  Target
(issue #13): with the movie ≤ 1.5× the time without.  Writes
``benchmarks/results/main_job.json``.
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

from benchmarks.machine import machine

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "demos" / "scenes" / "fig2_authors.toml"


def run_job(tmp: Path, movie: bool) -> dict:
    """One main job in a fresh process: its wall time and the stepping it reports."""
    cmd = [sys.executable, "-m", "t1taichi", "run", str(SCENE), "-o", str(tmp / "job.h5"),
           "--summary", str(tmp / "job.png"), "--quiet", "--json"]
    if movie:
        cmd += ["--movie", str(tmp / "job.mp4")]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
    summary = json.loads(proc.stdout[proc.stdout.index("{"):])
    return dict(wall_s=wall, stepping_s=summary["wall_time_s"], steps=summary["steps"])


def main(argv=None):
    parser = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" /
                                             "main_job.json"))
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    runs = {"without": [], "with": []}
    with tempfile.TemporaryDirectory(prefix="t1taichi-main-job-") as tmp:
        run_job(Path(tmp), movie=True)                      # warm-up: caches, page cache
        for k in range(args.repeats):
            for name in ("without", "with"):
                r = run_job(Path(tmp), movie=name == "with")
                runs[name].append(r)
                print(f"run {k + 1}/{args.repeats} {name:>7} the movie: {r['wall_s']:6.2f} s "
                      f"(stepping {r['stepping_s']:.2f} s)", flush=True)
        movie_kb = os.path.getsize(Path(tmp) / "job.mp4") / 1e3
    med = {name: statistics.median(r["wall_s"] for r in rs) for name, rs in runs.items()}
    stepping = statistics.median(r["stepping_s"] for rs in runs.values() for r in rs)
    result = dict(machine(), load_before=load_before, load_after=os.getloadavg()[0],
                  repeats=args.repeats, runs=runs, median_without_s=med["without"],
                  median_with_s=med["with"], ratio=med["with"] / med["without"],
                  movie_extra_s=med["with"] - med["without"], stepping_s=stepping,
                  movie_kb=movie_kb)
    print(f"\nREADME command 1: {med['without']:.2f} s without the movie, {med['with']:.2f} s "
          f"with it (median of {args.repeats}): {result['ratio']:.2f}x; the stepping alone "
          f"{stepping:.2f} s")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
