"""Random patches that run to the end: every run of a grid finishes on a mesh that stays valid.

    python -m benchmarks.random_runs                    # the grid below, 8 seeds
    python -m benchmarks.random_runs --seeds 2 --t-active 200 --n-cells 100
    python -m benchmarks.random_runs --only fig6_authors fig7_authors   # the authors' scenes
    python -m benchmarks.random_runs --only fig7_authors --first-seed 5 --seeds 4   # 5..8

Runs, through the sweep runner (local worker processes), the built-in random patch at 100 and
600 cells, β ∈ {0.5, 0.7}, f_pull ∈ {0.2, 0.3}, ``--seeds`` N random patches each
(``mesh.seed`` K..K+N−1 from ``--first-seed`` K = 1, noise seed 1), the scene's protocol and
dt (1000 t* of pulling, 1600 t* of activity at dt = 0.01), a frame every 100 t*; then the
authors' scenes ``demos/scenes/fig6_authors.toml`` and ``fig7_authors.toml`` with noise seeds
K..K+N−1 (they need ``../shared``).  Every recorded frame of every run is checked with
``Tissue.validate(unfolded=True)`` (the half-edge invariants and no crossed junctions) in the
worker, by the sweep's analysis hook :func:`check_frames`.

Writes ``benchmarks/results/random_runs.json`` (one row per run: status, the error of a
failed run, frames checked and invalid, T1 counts, host entries, wall time; per sweep the
commit it ran at), rewritten after every sweep and keeping the rows of runs not rerun, and
prints a table per grid point.  Each sweep resumes where it stopped (``--out``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from benchmarks.machine import commit, machine

ROOT = Path(__file__).resolve().parents[1]

RESULT = ROOT / "benchmarks" / "results" / "random_runs.json"
SCENES = ROOT / "demos" / "scenes"
LABELS = ("random", "fig6_authors", "fig7_authors")


def check_frames(source, events, scene) -> dict:
    """Sweep analysis hook: validate every recorded frame (folding included).

    Returns ``frames_checked``, ``frames_invalid``, ``first_invalid`` (the step and the
    error of the first invalid frame, or None) and the T1 onset ``first_forward_ta`` (t* after
    activation, None without a forward T1 in the active phase).
    """
    import numpy as np

    from t1taichi.events import FORWARD
    from t1taichi.mesh import MeshError, Tissue

    checked = invalid = 0
    first = None
    frames = source if isinstance(source, list) else (source[i] for i in range(len(source)))
    for f in frames:
        t = Tissue.from_arrays(f["x"], f["edge_vertices"], f["edge_cells"], f["cell_offsets"],
                               f["cell_vertices"], f["cell_type"], f["vertex_pull"], f["l0"],
                               f["myosin"])
        checked += 1
        try:
            t.validate(unfolded=True)
        except MeshError as err:
            invalid += 1
            first = first or f"step {int(f['step'])}: {err}"
    t_pull = scene.protocol.t_pull
    fwd = np.sort(events["t"][(events["kind"] == FORWARD) & (events["t"] >= t_pull)])
    return {"frames_checked": checked, "frames_invalid": invalid, "first_invalid": first,
            "first_forward_ta": float(fwd[0] - t_pull) if len(fwd) else None,
            "n_forward_active": int(len(fwd))}


def _spec(name, scene, grid, fixed, seeds):
    from t1taichi.sweep import SweepSpec

    return SweepSpec.from_dict({
        "sweep": {"name": name, "scene": str(scene), "seeds": list(seeds)},
        "grid": grid, "fixed": fixed,
        "output": {"trajectories": True, "analysis": "benchmarks.random_runs:check_frames"},
    })


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8, help="how many seeds (default: 8)")
    ap.add_argument("--first-seed", type=int, default=1,
                    help="the first of them (default: 1); rows of other seeds are kept")
    ap.add_argument("--n-cells", type=int, nargs="+", default=[100, 600])
    ap.add_argument("--t-active", type=float, default=None, help="default: the scenes' 1600")
    ap.add_argument("--t-pull", type=float, default=None, help="default: the scenes' 1000")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", nargs="+", choices=LABELS, default=list(LABELS),
                    help="the sweeps to run (default: all); the result file keeps the rows "
                         "of the others")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "bench_random_runs")
    ap.add_argument("--result", type=Path, default=RESULT, help="the JSON to write")
    args = ap.parse_args(argv)

    from t1taichi.sweep import run_sweep

    every = 10000  # 100 t* at dt = 0.01
    fixed = {"run.arch": "cpu", "record.every": every}
    scale = {f"protocol.{k}": v for k, v in (("t_active", args.t_active),
                                              ("t_pull", args.t_pull)) if v is not None}
    fixed.update(scale)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    sweeps = []
    if "random" in args.only:
        sweeps.append(("random", _spec("random_runs", "random",
                                       {"mesh.n_cells": args.n_cells, "model.beta": [0.5, 0.7],
                                        "model.f_pull": [0.2, 0.3], "mesh.seed": list(seeds)},
                                       fixed, [1])))
    authors = [n for n in LABELS[1:] if n in args.only]
    if authors and not (ROOT.parent / "shared" / "data").exists():
        print(f"skipping {', '.join(authors)}: they read ../shared/data, which is absent")
        authors = []
    fixed_a = {"run.arch": "cpu", "record.every": 2000, **scale}  # 20 t* active, 200 pulling
    for name in authors:
        sweeps.append((name, _spec(name, SCENES / f"{name}.toml", {}, fixed_a, seeds)))
    for label, spec in sweeps:
        t0 = time.perf_counter()
        result = run_sweep(spec, workers=args.workers, out_dir=args.out / label, progress=True)
        rows = [{"sweep": label, **{k: row.get(k) for k in (
                "mesh.n_cells", "model.beta", "model.f_pull", "mesh.seed", "seed", "status",
                "error", "t", "n_t1", "n_collapse", "n_backward", "analysis.frames_checked",
                "analysis.frames_invalid", "analysis.first_invalid",
                "analysis.first_forward_ta", "analysis.n_forward_active", "run_wall_time_s",
                "steps")}} for row in result.rows]
        _merge(args.result, label, rows, time.perf_counter() - t0, args.workers)
    rows = json.loads(args.result.read_text())["rows"] if args.result.exists() else []
    _print_table(rows)
    return 0


def _merge(path: Path, label: str, rows: list, wall: float, workers: int) -> None:
    """Replace the rows of the runs just made in the result file (written after every sweep);
    each row names the commit it ran at."""
    data = json.loads(path.read_text()) if path.exists() else {}
    head = commit(ROOT)
    done = {_run_key(r) for r in rows}
    old = [r for r in data.get("rows", []) if _run_key(r) not in done]
    sweeps = data.setdefault("sweeps", {})
    for r in old:  # rows written before rows named their commit: the sweep's
        r.setdefault("commit", sweeps.get(r["sweep"], {}).get("commit"))
    data["machine"] = machine()
    data["rows"] = old + [{**r, "commit": head} for r in rows]
    mine = [r for r in data["rows"] if r["sweep"] == label]
    sweeps[label] = {"commit": ", ".join(sorted({str(r["commit"]) for r in mine})),
                     "wall_s": wall, "workers": workers, "runs": len(mine)}
    data.pop("wall_s", None)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))


def _run_key(row: dict) -> tuple:
    """What names one run of the grid: sweep, cells, β, f_pull, mesh seed, noise seed."""
    return tuple(row.get(k) for k in ("sweep", "mesh.n_cells", "model.beta", "model.f_pull",
                                      "mesh.seed", "seed"))


def _print_table(rows) -> None:
    from collections import defaultdict

    groups = defaultdict(list)
    for r in rows:
        groups[(r["sweep"], r.get("mesh.n_cells"), r.get("model.beta"),
                r.get("model.f_pull"))].append(r)
    print("| scene | cells | β | f_pull | finished | frames valid | raw collapses | forward "
          "T1s (active) | first forward (t* after activation) | run time per run (s, median) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for key, rs in groups.items():
        ok = sum(r["status"] == "ok" for r in rs)
        frames = sum(r.get("analysis.frames_checked") or 0 for r in rs)
        bad = sum(r.get("analysis.frames_invalid") or 0 for r in rs)
        onset = [r["analysis.first_forward_ta"] for r in rs
                 if r.get("analysis.first_forward_ta") is not None]
        nfwd = [r.get("analysis.n_forward_active") or 0 for r in rs]
        ncol = [r.get("n_collapse") or 0 for r in rs]
        wall = [r.get("run_wall_time_s") or 0 for r in rs]
        print(f"| {key[0]} | {key[1] or 615} | {key[2] if key[2] is not None else '-'} | "
              f"{key[3] if key[3] is not None else '-'} | {ok}/{len(rs)} | "
              f"{frames - bad}/{frames} | {sum(ncol) / len(rs):.0f} | "
              f"{sum(nfwd) / len(rs):.1f} | "
              f"{(min(onset) if onset else float('nan')):.0f}–"
              f"{(max(onset) if onset else float('nan')):.0f} | "
              f"{statistics.median(wall):.0f} |")
    for r in rows:
        if r["status"] != "ok":
            print(f"failed: {r['sweep']} {r.get('mesh.n_cells')} {r.get('model.beta')} "
                  f"{r.get('model.f_pull')} seed {r.get('mesh.seed') or r.get('seed')}: "
                  f"{r.get('error')}")


if __name__ == "__main__":
    raise SystemExit(main())
