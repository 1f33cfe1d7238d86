"""``t1taichi junction``: the single-junction figures (paper Fig. 1B, 1C, S1B, S1C) or one run.

Without simulation options it draws the four figures into ``-o DIR`` (default
``out/junction``) as PNG and PDF and prints their paths.  With any of ``--B --beta --T-ext
--tau-v --tau-m --m-init --t-end`` it simulates one junction (other parameters from
:class:`t1taichi.config.JunctionParams`) and prints a summary, or a JSON object with
``--json``.  In a simulation ``-o DIR`` also writes the trajectory as
``DIR/junction_trajectory.csv``; in figure mode ``--json`` prints ``{"figures": [paths]}``.

Examples
--------
::

    t1taichi junction                          # figures into out/junction/
    t1taichi junction --B 0.15 --json          # one junction; collapses at t ≈ 108.6 t*
    t1taichi junction --B 0.25 --t-end 2000    # no T1: l -> l_eq = 0.0861 a
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from t1taichi.config import ConfigError, JunctionParams

#: Simulation options: (flag, JunctionParams field or None for t_end, help).
_SIM_OPTIONS = (
    ("--B", "B", "barrier stiffness B (k)"),
    ("--beta", "beta", "activity beta (k a)"),
    ("--T-ext", "T_ext", "external tension T_ext (k a)"),
    ("--tau-v", "tau_v", "viscoelastic time tau_v (t*)"),
    ("--tau-m", "tau_m", "myosin time tau_m (t*)"),
    ("--m-init", "m_init", "initial myosin m(0)"),
)
#: Default end time of a single run (t*): B = 0 collapses by ~90 t*, and for B > F_C/a the
#: slowest relaxation time at the Fig. 1C values is ~40 t*, so l is within 1e-10 of l_eq.
DEFAULT_T_END = 1000.0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``junction`` on the top-level subparsers."""
    defaults = JunctionParams()
    parser = subparsers.add_parser(
        "junction", help="single-junction model: paper figures or one simulation",
        description="Single active junction (paper eqs. 1-3, Fig. 1, Fig. S1). Without "
        "simulation options: write Fig. 1B, 1C, S1B, S1C as PNG and PDF into DIR. With any "
        "simulation option: simulate one junction and print a summary (or JSON). Units: "
        "length a, time t* = zeta/k, force k a.")
    parser.add_argument("-o", "--output", metavar="DIR", type=Path, default=None,
                        help="output folder (figures; default out/junction) or, for a "
                        "simulation, where junction_trajectory.csv is written")
    sim = parser.add_argument_group("simulation options (any of them runs one junction)")
    for flag, name, text in _SIM_OPTIONS:
        # type=float parses "nan" and "inf", so they reach JunctionParams' validation.
        sim.add_argument(flag, dest=name, type=float, default=None, metavar="X",
                         help=f"{text} [default {getattr(defaults, name):g}]")
    sim.add_argument("--t-end", dest="t_end", type=float, default=None, metavar="T",
                     help=f"end time (t*) [default {DEFAULT_T_END:g}]")
    parser.add_argument("--json", action="store_true",
                        help="print the result as one JSON object (the simulation summary, "
                        "or {\"figures\": [paths]})")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress messages on stderr")
    parser.set_defaults(func=run)
    return parser


def _finite_or_none(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _simulate(args) -> int:
    from t1taichi.junction import (
        barrier_length,
        contraction_force,
        critical_beta,
        m_eq,
        simulate,
    )

    changes = {name: getattr(args, name) for _, name, _ in _SIM_OPTIONS
               if getattr(args, name) is not None}
    params = JunctionParams(**changes)
    t_end = DEFAULT_T_END if args.t_end is None else args.t_end
    if not (math.isfinite(t_end) and t_end > 0):
        raise ConfigError(f"t_end = {t_end!r} is out of range: expected a finite number > 0")
    if not args.quiet and not args.json:
        print(f"simulating one junction to t = {t_end:g} t* ...", file=sys.stderr)
    result = simulate(params, t_end)
    fc = float(contraction_force(params.T_ext, params.beta, params))
    summary = {
        "collapsed": bool(result.collapsed),
        "t_collapse": result.t_collapse,
        "t_end": t_end,
        "l_final": result.l_final,
        "l0_final": result.l0_final,
        "m_final": result.m_final,
        "F_C": fc,
        "m_eq": float(m_eq(params.T_ext, params)),
        "beta_c": _finite_or_none(critical_beta(params.T_ext, params)),
        "l_eq": barrier_length(params),
        "B_threshold": fc / params.a,
        "params": params.to_dict(),
    }
    if args.output is not None:
        args.output.mkdir(parents=True, exist_ok=True)
        csv = args.output / "junction_trajectory.csv"
        with csv.open("w") as fh:
            fh.write("# t (t*), l (a), l0 (a), m, T (k a)\n")
            for row in zip(result.t, result.l, result.l0, result.m, result.T, strict=True):
                fh.write(",".join(f"{v:.12g}" for v in row) + "\n")
        summary["trajectory_csv"] = str(csv)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
        return 0
    p = params
    print(f"single junction: B = {p.B:g} k, beta = {p.beta:g} k a, T_ext = {p.T_ext:g} k a, "
          f"tau_v = {p.tau_v:g} t*, tau_m = {p.tau_m:g} t*, m(0) = {p.m_init:g}")
    beta_c = summary["beta_c"]
    print(f"  F_C = {fc:.6g} k a, m_eq = {summary['m_eq']:.6g}, beta_c = "
          f"{'inf' if beta_c is None else format(beta_c, '.6g')} k a, T1 possible for "
          f"B < F_C/a = {fc / p.a:.6g} k")
    if result.collapsed:
        print(f"  collapsed (T1, l = 0) at t = {result.t_collapse:.6g} t*; "
              f"m = {result.m_final:.6g}")
    else:
        leq = summary["l_eq"]
        extra = "" if leq is None else f" (l_eq = {leq:.6g} a)"
        print(f"  no collapse by t = {t_end:g} t*: l = {result.l_final:.6g} a{extra}, "
              f"l - l0 = {result.l_final - result.l0_final:.3g} a, m = {result.m_final:.6g}")
    if "trajectory_csv" in summary:
        print(f"  trajectory: {summary['trajectory_csv']}")
    return 0


def _figures(args) -> int:
    from t1taichi.plots.junction_figs import write_figures

    outdir = Path("out/junction") if args.output is None else args.output
    progress = None if args.quiet else (lambda msg: print(msg, file=sys.stderr))
    paths = write_figures(outdir, progress=progress)
    if args.json:
        print(json.dumps({"figures": [str(p) for p in paths]}, indent=2))
    else:
        for path in paths:
            print(path)
    return 0


def run(args) -> int:
    """Run ``t1taichi junction``; returns the exit status."""
    simulating = args.t_end is not None or any(getattr(args, name) is not None
                                               for _, name, _ in _SIM_OPTIONS)
    return _simulate(args) if simulating else _figures(args)
