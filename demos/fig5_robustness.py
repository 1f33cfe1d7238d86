"""Paper Fig. 5: robustness of the central T1 over the time scales (τ_v, τ_m).

Runs the sweep ``demos/sweeps/fig5_robustness.toml`` (the authors' Fig. 2 script parameters,
``demos/scenes/fig2_authors.toml``, at β = 1.0, f_pull = 0.15, over a log grid of τ_v and
τ_m with several noise seeds per point) and writes into ``-o`` (default
``out/demos/fig5``):

- ``results.csv``: the sweep table, one row per run (docs/SWEEPS.md), with
  ``points.jsonl`` and ``sweep.json`` (the run resumes where it stopped);
- ``fig5_table.csv``: one row per (τ_v, τ_m): P(central T1), P(any T1) with Wilson
  intervals, mean τ_c and the peak (most negative) ε_xx − ε_yy with bootstrap intervals
  (:func:`t1taichi.sweep.aggregate.aggregate`);
- ``fig5_robustness.png``: P(central T1) over (τ_v, τ_m) (Fig. 5A), τ_c against τ_v per
  τ_m (Fig. 5B), peak ε_xx − ε_yy against τ_v per τ_m (Fig. 5C).

The default size runs in minutes on two cores (docs/REPRODUCTION.md); ``--paper`` asks for
the paper's (32 seeds, τ_v from 1 to 1000 and τ_m from 10 to 1000, 1600 t* of activity)::

    python demos/fig5_robustness.py
    python demos/fig5_robustness.py --seeds 8 --tau-v 5,10,20,40,80
    python demos/fig5_robustness.py --paper -o out/demos/fig5_paper
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
if str(ROOT.parent) not in sys.path:  # run from a checkout without installing the package
    sys.path.insert(0, str(ROOT.parent))

SWEEP = ROOT / "sweeps" / "fig5_robustness.toml"
KEYS = ["model.tau_v", "model.tau_m"]
#: The paper's Figs. 2-4 time scales, reported on their own.
DEFAULT_POINT = {"model.tau_v": 20.0, "model.tau_m": 100.0}
PAPER = {"n_seeds": 32, "tau_v": [1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0],
         "tau_m": [10.0, 30.0, 100.0, 300.0, 1000.0], "t_active": 1600.0}


def parse_args(argv=None):
    from t1taichi.sweep.reproduction import add_sweep_arguments, float_list

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="noise seeds per grid point "
                    "(default: the sweep file's 3; --paper: 32)")
    ap.add_argument("--tau-v", type=float_list, default=None, metavar="T1,T2,...",
                    help="viscoelastic times τ_v (t*) (default: the sweep file's)")
    ap.add_argument("--tau-m", type=float_list, default=None, metavar="T1,T2,...",
                    help="myosin times τ_m (t*) (default: the sweep file's)")
    ap.add_argument("--beta", type=float, default=None, help="activity (default 1.0 f*)")
    ap.add_argument("--f-pull", type=float, default=None,
                    help="pulling force (default 0.15 f*)")
    ap.add_argument("--t-active", type=float, default=None,
                    help="active phase (t*) (default 400; --paper: 1600)")
    ap.add_argument("--t-pull", type=float, default=None,
                    help="pulling phase (t*) (default: the scene's 1000)")
    ap.add_argument("--paper", action="store_true",
                    help="the paper's size: 32 seeds, tau_v 1-1000, tau_m 10-1000, 1600 t* "
                    "(days on a few cores)")
    add_sweep_arguments(ap, Path("out/demos/fig5"))
    return ap.parse_args(argv)


def build_spec(args):
    """The sweep of these arguments: the sweep file, resized."""
    from t1taichi.sweep.reproduction import edited_sweep, set_given

    grid, fixed = {}, {}
    n_seeds = args.seeds
    if args.paper:
        n_seeds = n_seeds or PAPER["n_seeds"]
        grid = {"model.tau_v": PAPER["tau_v"], "model.tau_m": PAPER["tau_m"]}
        fixed["protocol.t_active"] = PAPER["t_active"]
    set_given(grid, args, {"tau_v": "model.tau_v", "tau_m": "model.tau_m"})
    set_given(fixed, args, {"beta": "model.beta", "f_pull": "model.f_pull",
                            "t_active": "protocol.t_active", "t_pull": "protocol.t_pull"})
    return edited_sweep(SWEEP, n_seeds=n_seeds, grid=grid, fixed=fixed)


def main(argv=None) -> int:
    from t1taichi.plots.reproduction import fig_robustness
    from t1taichi.scenes import load_scene
    from t1taichi.sweep.reproduction import report_demo, run_demo

    args = parse_args(argv)
    spec = build_spec(args)
    scene = load_scene(spec.scene, overrides=spec.fixed)
    t_active = scene.protocol.t_active_for(scene.params)
    demo = run_demo(spec, args, KEYS, "fig5_table.csv", eps_key="analysis.eps_xx_minus_yy")
    title = (f"hexagonal inclusion (fig2_authors), beta = {scene.params.beta:g}, "
             f"f_pull = {scene.params.f_pull:g}, {len(spec.seeds)} seeds per point, "
             f"{t_active:g} t* active (paper: 32 seeds)")
    png = args.out / "fig5_robustness.png"
    fig_robustness(demo.agg, title=title).savefig(png)
    report_demo(demo, DEFAULT_POINT, lambda row: (
        f"tau_v = {row['model.tau_v']:g}, tau_m = {row['model.tau_m']:g}: "
        f"P(central T1) = {row['p_central']:.2f}, P(any T1) = {row['p_any_t1']:.2f}, "
        f"tau_c = {row['tau_c_mean']:.0f} t*, "
        f"peak eps_xx - eps_yy = {row['eps_peak_mean']:.3f} "
        f"[{row['eps_peak_lo']:.3f}, {row['eps_peak_hi']:.3f}]"), png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
