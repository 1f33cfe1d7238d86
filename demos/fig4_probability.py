"""Paper Fig. 4: where the hexagonal inclusion makes its central T1, over (f_pull, β).

Runs the sweep ``demos/sweeps/fig4_probability.toml`` (the authors' Fig. 2 script
parameters, ``demos/scenes/fig2_authors.toml``, over a grid of f_pull and β with several
noise seeds per point) and writes into ``-o`` (default ``out/demos/fig4``):

- ``results.csv``: the sweep table, one row per run (docs/SWEEPS.md), with
  ``points.jsonl`` and ``sweep.json`` (the run resumes where it stopped);
- ``fig4_table.csv``: one row per (f_pull, β): P(central T1) and P(any T1) with Wilson
  intervals, mean τ_c and ε_xx − ε_yy at 400 t* with bootstrap intervals
  (:func:`t1taichi.sweep.aggregate.aggregate`);
- ``fig4_probability.png``: P(central T1) with the 50 % contour of P(any T1) (Fig. 4A),
  P(any T1), ε_xx − ε_yy against f_pull per β (Fig. 4B), τ_c (Fig. 4C).

The default size runs in minutes on two cores (docs/REPRODUCTION.md); ``--paper`` asks for
the paper's (32 seeds, a finer grid, the scene's full 800 t* of activity)::

    python demos/fig4_probability.py
    python demos/fig4_probability.py --seeds 8 --workers 2
    python demos/fig4_probability.py --paper -o out/demos/fig4_paper
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
if str(ROOT.parent) not in sys.path:  # run from a checkout without installing the package
    sys.path.insert(0, str(ROOT.parent))

SWEEP = ROOT / "sweeps" / "fig4_probability.toml"
KEYS = ["model.f_pull", "model.beta"]
#: The paper's Figs. 2-3 point, reported on its own.
DEFAULT_POINT = {"model.f_pull": 0.15, "model.beta": 0.8}
PAPER = {"n_seeds": 32, "beta": [0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4],
         "f_pull": [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3]}


def parse_args(argv=None):
    from t1taichi.sweep.reproduction import add_sweep_arguments, float_list

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="noise seeds per grid point "
                    "(default: the sweep file's 4; --paper: 32)")
    ap.add_argument("--beta", type=float_list, default=None, metavar="B1,B2,...",
                    help="activities β (f*) (default: the sweep file's)")
    ap.add_argument("--f-pull", type=float_list, default=None, metavar="F1,F2,...",
                    help="pulling forces (f*) (default: the sweep file's)")
    ap.add_argument("--t-active", type=float, default=None, help="active phase (t*); "
                    "default 410 (--paper: the scene's 800); >= 405 for ε at 400 t*")
    ap.add_argument("--t-pull", type=float, default=None,
                    help="pulling phase (t*) (default: the scene's 1000)")
    ap.add_argument("--paper", action="store_true",
                    help="the paper's size: 32 seeds, β 0-1.4 by 0.2, f_pull 0-0.3 by 0.05, "
                    "800 t* of activity (1792 runs: ≈ 45 min on 2 cores, docs/PERFORMANCE.md)")
    add_sweep_arguments(ap, Path("out/demos/fig4"))
    return ap.parse_args(argv)


def build_spec(args):
    """The sweep of these arguments: the sweep file, resized."""
    from t1taichi.sweep.reproduction import edited_sweep, set_given

    grid, fixed = {}, {}
    n_seeds = args.seeds
    if args.paper:
        n_seeds = n_seeds or PAPER["n_seeds"]
        grid = {"model.beta": PAPER["beta"], "model.f_pull": PAPER["f_pull"]}
        fixed["protocol.t_active"] = None  # the scene's own 800 t*
    set_given(grid, args, {"beta": "model.beta", "f_pull": "model.f_pull"})
    set_given(fixed, args, {"t_active": "protocol.t_active", "t_pull": "protocol.t_pull"})
    return edited_sweep(SWEEP, n_seeds=n_seeds, grid=grid, fixed=fixed)


def main(argv=None) -> int:
    from t1taichi.analysis.summary import CE_TIME, CE_WINDOW
    from t1taichi.plots.reproduction import fig_probability
    from t1taichi.scenes import load_scene
    from t1taichi.sweep.reproduction import report_demo, run_demo

    args = parse_args(argv)
    spec = build_spec(args)
    scene = load_scene(spec.scene, overrides=spec.fixed)
    t_active = scene.protocol.t_active_for(scene.params)
    if t_active >= CE_TIME + 0.5 * CE_WINDOW:   # the paper's ε: at 400 t*, over 10 t*
        eps_key, eps_label = "analysis.eps_xx_minus_yy_400", "at 400 $t^*$"
    else:                                       # a short run: its last frame
        eps_key, eps_label = "analysis.eps_xx_minus_yy", f"at {t_active:g} $t^*$ (end)"
    demo = run_demo(spec, args, KEYS, "fig4_table.csv", eps_key=eps_key)
    title = (f"hexagonal inclusion (fig2_authors), {len(spec.seeds)} seeds per point, "
             f"{t_active:g} t* active (paper: 32 seeds)")
    png = args.out / "fig4_probability.png"
    fig_probability(demo.agg, eps_label=eps_label, title=title).savefig(png)
    report_demo(demo, DEFAULT_POINT, lambda row: (
        f"beta = {row['model.beta']:g}, f_pull = {row['model.f_pull']:g}: "
        f"P(central T1) = {row['p_central']:.2f} "
        f"[{row['p_central_lo']:.2f}, {row['p_central_hi']:.2f}], "
        f"tau_c = {row['tau_c_mean']:.0f} t*, "
        f"eps_xx - eps_yy {eps_label.replace('$', '').replace('^', '')} = "
        f"{row['eps_mean']:.3f} [{row['eps_lo']:.3f}, {row['eps_hi']:.3f}]"), png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
