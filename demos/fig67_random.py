"""Paper Figs. 6–7: the random patch over (f_pull, β): snapshots and convergence–extension.

Runs the sweep ``demos/sweeps/fig67_random.toml`` (the built-in centroidal-Voronoi patch
with the authors' Fig. 6 script parameters, over a grid of f_pull and β, each point on
several independent random patches) and writes into ``-o`` (default ``out/demos/fig67``):

- ``results.csv``: the sweep table, one row per run (docs/SWEEPS.md), with
  ``points.jsonl``, ``sweep.json`` and ``trajectories/<point id>.h5`` (the run resumes
  where it stopped);
- ``fig67_table.csv``: one row per (f_pull, β): ε_xx − ε_yy of the active cells at the end
  of the run and the tension, myosin and shape polarisation (xx, yy) with bootstrap
  intervals over patches, the mean numbers of net (flicker-filtered) and raw forward T1s
  and of collapses after activation (:func:`t1taichi.sweep.aggregate.aggregate`);
- ``fig67_random.png``: the phase diagram of snapshots (Fig. 6; first patch of each
  point, junctions coloured by myosin or tension) at ``--snapshot-time`` after activation,
  ε_xx − ε_yy against f_pull per β with 95 % bootstrap intervals (Fig. 7C), the
  polarisation against f_pull at β = 0.5 (Fig. 7D) and the forward-T1 counts.

The default size runs in minutes on two cores (docs/REPRODUCTION.md); ``--paper`` asks for
the paper's (600 cells, 33 patches per point, a 5 × 6 grid, 1600 t* of activity)::

    python demos/fig67_random.py
    python demos/fig67_random.py --n-cells 300 --seeds 5 --color tension
    python demos/fig67_random.py --paper -o out/demos/fig67_paper
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
if str(ROOT.parent) not in sys.path:  # run from a checkout without installing the package
    sys.path.insert(0, str(ROOT.parent))

SWEEP = ROOT / "sweeps" / "fig67_random.toml"
KEYS = ["model.f_pull", "model.beta"]
#: The paper's Fig. 6 / 7A point, reported on its own.
DEFAULT_POINT = {"model.f_pull": 0.2, "model.beta": 0.5}
PAPER = {"n_cells": 600, "n_patches": 33, "beta": [0.3, 0.4, 0.5, 0.6, 0.7],
         "f_pull": [0.05, 0.1, 0.15, 0.2, 0.25, 0.3], "t_active": 1600.0}
#: The paper's snapshots are taken about 700 t* after activation.
SNAPSHOT_TIME = 700.0


def parse_args(argv=None):
    from t1taichi.sweep.reproduction import add_sweep_arguments, float_list

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="random patches per grid point "
                    "(mesh seeds 1..N; default: the sweep file's 3; --paper: 33)")
    ap.add_argument("--n-cells", type=int, default=None,
                    help="cells of each patch (default 100; --paper: 600)")
    ap.add_argument("--beta", type=float_list, default=None, metavar="B1,B2,...",
                    help="activities β (f*) (default: the sweep file's)")
    ap.add_argument("--f-pull", type=float_list, default=None, metavar="F1,F2,...",
                    help="pulling forces (f*) (default: the sweep file's)")
    ap.add_argument("--t-active", type=float, default=None,
                    help="active phase (t*) (default 700; --paper: 1600)")
    ap.add_argument("--t-pull", type=float, default=None,
                    help="pulling phase (t*) (default 1000)")
    ap.add_argument("--snapshot-time", type=float, default=SNAPSHOT_TIME,
                    help="snapshots this long after activation (t*), or the last frame of "
                    "a shorter run (default 700, as the paper)")
    ap.add_argument("--color", choices=("myosin", "tension"), default="myosin",
                    help="junction colour of the snapshots")
    ap.add_argument("--paper", action="store_true",
                    help="the paper's size: 600 cells, 33 patches, beta 0.3-0.7, f_pull "
                    "0.05-0.3, 1600 t* (days on a few cores)")
    add_sweep_arguments(ap, Path("out/demos/fig67"))
    return ap.parse_args(argv)


def build_spec(args):
    """The sweep of these arguments: the sweep file, resized."""
    from t1taichi.sweep.reproduction import edited_sweep, set_given

    grid, fixed = {}, {}
    n_patches = args.seeds
    if args.paper:
        n_patches = n_patches or PAPER["n_patches"]
        grid = {"model.beta": PAPER["beta"], "model.f_pull": PAPER["f_pull"]}
        fixed = {"mesh.n_cells": PAPER["n_cells"], "protocol.t_active": PAPER["t_active"]}
    if n_patches:
        grid["mesh.seed"] = list(range(1, n_patches + 1))
    set_given(grid, args, {"beta": "model.beta", "f_pull": "model.f_pull"})
    set_given(fixed, args, {"n_cells": "mesh.n_cells", "t_active": "protocol.t_active",
                            "t_pull": "protocol.t_pull"})
    return edited_sweep(SWEEP, grid=grid, fixed=fixed)


def snapshots(rows, out: Path, t_pull: float, when: float) -> dict:
    """{(f_pull, β): frame} from the first patch of each point that left a trajectory.

    A run that stopped (a stability guard) gives its last frame, labelled with its time.
    """
    from t1taichi.io import open_trajectory

    picked = {}
    for row in sorted(rows, key=lambda r: (r.get("mesh.seed", 0), r["index"])):
        key = (float(row["model.f_pull"]), float(row["model.beta"]))
        path = out / "trajectories" / f"{row['point_id']}.h5"
        if key in picked or not path.exists():
            continue
        try:
            with open_trajectory(path) as traj:
                if len(traj) == 0:
                    continue
                times = np.asarray(traj.times)
                frame = dict(traj[int(np.argmin(np.abs(times - (t_pull + when))))])
        except (OSError, ValueError):
            continue
        age = float(frame["t"]) - t_pull
        frame["label"] = (f"t = {age:.0f} t*" if row.get("status") == "ok"
                          else f"stopped at {age:.0f} t*")
        picked[key] = frame
    return picked


def main(argv=None) -> int:
    from t1taichi.plots.reproduction import fig_random
    from t1taichi.scenes import load_scene
    from t1taichi.sweep.aggregate import POLARISATION_COLUMNS
    from t1taichi.sweep.reproduction import report_demo, run_demo

    args = parse_args(argv)
    spec = build_spec(args)
    scene = load_scene(spec.scene, overrides={**spec.fixed, "mesh.seed": 1})
    t_active = scene.protocol.t_active_for(scene.params)
    types = np.bincount(np.asarray(scene.tissue.cell_type), minlength=3)
    demo = run_demo(spec, args, KEYS, "fig67_table.csv", eps_key="analysis.eps_xx_minus_yy",
                    extra=POLARISATION_COLUMNS)
    n_patches = len(spec.grid.get("mesh.seed", [None]))
    title = (f"random patch, {scene.tissue.n_cells} cells ({types[2]} active, first patch), "
             f"{n_patches} patches per point, {t_active:g} t* active "
             f"(paper: 600 cells, 33 patches, 1600 t*)")
    snaps = snapshots(demo.result.rows, args.out, scene.protocol.t_pull,
                      min(args.snapshot_time, t_active))
    png = args.out / "fig67_random.png"
    fig_random(demo.agg, snaps, color=args.color, title=title).savefig(png)
    report_demo(demo, DEFAULT_POINT, lambda row: (
        f"beta = {row['model.beta']:g}, f_pull = {row['model.f_pull']:g}: "
        f"eps_xx - eps_yy (end) = {row['eps_mean']:.3f} [{row['eps_lo']:.3f}, "
        f"{row['eps_hi']:.3f}] over {row['eps_n']} patches; forward T1s after "
        f"activation per run: {row['n_t1_net_mean']:.1f} net, "
        f"{row['n_t1_raw_mean']:.0f} raw; {row['n_collapse_mean']:.0f} collapses"
        if math.isfinite(row["eps_mean"]) else "no finished run at the paper's point"), png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
