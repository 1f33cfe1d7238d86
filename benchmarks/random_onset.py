"""Onset, net forward T1s and convergence–extension of the random-patch runs (paper Figs. 6–7).

    python -m benchmarks.random_onset [--out out/bench_random_runs]

Reads the trajectories that :mod:`benchmarks.random_runs` wrote (600-cell built-in
patches and the authors' 615-cell mesh, 8 runs per point, 1600 t* of activity) and, per run,
with :func:`t1taichi.analysis.summary.run_analysis` (active cells, flicker window 5 t*):

* the onset: the first forward T1 after activation (raw, and the first one the flicker filter
  keeps), t*;
* net forward T1s (flicker-filtered) in the first 100, 300 and 700 t* and over the run;
* ε_xx − ε_yy of ε_tot at 700 t* after activation (the frame nearest to it).

Writes ``benchmarks/results/random_onset.json`` (replacing the rows of the runs found under
``--out``, keeping the others: a sweep run in parts, or elsewhere) and prints a table of
means and ranges per point, to set beside the paper and the reference behaviour
(docs/REPRODUCTION.md).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

RESULT = ROOT / "benchmarks" / "results" / "random_onset.json"
WINDOWS = (100.0, 300.0, 700.0)


def analyse(path: Path) -> dict:
    from t1taichi.analysis.summary import run_analysis
    from t1taichi.events import FORWARD
    from t1taichi.io import open_trajectory

    with open_trajectory(path) as traj:
        cfg = traj.config
        res = run_analysis(traj, region="active")
        ev = traj.events
        n_cells = len(traj[0]["cell_type"])
    t_pull = res.t_pull
    fwd_raw = np.sort(ev["t"][(ev["kind"] == FORWARD) & (ev["t"] >= t_pull)]) - t_pull
    fl = res.flicker  # all forward T1s in time order, and which survive the flicker filter
    net_t = fl.forward["t"][fl.kept]
    fwd_net = np.sort(net_t[net_t >= t_pull]) - t_pull
    series = res.texture
    ce = series.eps_xx_minus_yy
    k = int(np.argmin(np.abs(series.t - (t_pull + 700.0))))
    row = {
        "file": path.name,
        "beta": cfg["model"]["beta"], "f_pull": cfg["model"]["f_pull"],
        "scene": cfg["scene"].get("name"), "n_cells": n_cells,
        "onset_raw": float(fwd_raw[0]) if len(fwd_raw) else None,
        "onset_net": float(fwd_net[0]) if len(fwd_net) else None,
        "eps_700": float(ce[k]) if np.isfinite(ce[k]) else None,
        "t_eps": float(series.t[k] - t_pull),
        "n_forward_raw": int(len(fwd_raw)), "n_forward_net": int(len(fwd_net)),
        "n_collapse_active": int(np.count_nonzero((ev["kind"] == 0) & (ev["t"] >= t_pull))),
    }
    for w in WINDOWS:
        row[f"net_by_{int(w)}"] = int(np.count_nonzero(fwd_net <= w))
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "bench_random_runs")
    ap.add_argument("--min-cells", type=int, default=600)
    args = ap.parse_args(argv)
    rows = []
    for path in sorted(args.out.glob("*/trajectories/*.h5")):
        try:
            row = analyse(path)
        except Exception as err:  # a run stopped before 700 t* still reports what it has
            row = {"file": path.name, "error": f"{type(err).__name__}: {err}"}
        row["sweep"] = path.parent.parent.name
        if row.get("n_cells", args.min_cells) >= args.min_cells:
            rows.append(row)
    # the rows of runs whose trajectories are not here (run elsewhere, or earlier) are kept
    found = {(r["sweep"], r["file"]) for r in rows}
    if RESULT.exists():
        rows = [r for r in json.loads(RESULT.read_text())
                if (r.get("sweep"), r.get("file")) not in found] + rows
    RESULT.write_text(json.dumps(rows, indent=1))
    groups = defaultdict(list)
    for r in rows:
        if "error" not in r:
            groups[(r["sweep"], r["n_cells"], r["beta"], r["f_pull"])].append(r)
    print("| patch | β | f_pull | runs | first forward T1, t* after activation (raw; net) | "
          "net forward T1s by 100 / 300 / 700 t* | net over 1600 t* | ε_xx − ε_yy at 700 t* |")
    print("|---|---|---|---|---|---|---|---|")
    for (sweep, n, beta, f), rs in sorted(groups.items()):
        def stat(key, fmt="{:.0f}", rs=rs):
            v = [r[key] for r in rs if r.get(key) is not None]
            if not v:
                return "—"
            return (fmt.format(np.mean(v)) + " [" + fmt.format(min(v)) + ", "
                    + fmt.format(max(v)) + "]")
        name = "authors' 615" if sweep.endswith("authors") else f"CVT {n}"
        print(f"| {name} ({sweep}) | {beta:g} | {f:g} | {len(rs)} | {stat('onset_raw')}; "
              f"{stat('onset_net')} | " + " / ".join(
                  f"{np.mean([r[f'net_by_{int(w)}'] for r in rs]):.1f}" for w in WINDOWS)
              + f" | {stat('n_forward_net', '{:.1f}')} | {stat('eps_700', '{:+.2f}')} |")
    for r in rows:
        if "error" in r:
            print(f"not analysed: {r['sweep']} {r['file']}: {r['error']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
