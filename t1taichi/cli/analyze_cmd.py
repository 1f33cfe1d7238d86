"""``t1taichi analyze traj.h5``: Graner strain tensors, T1 statistics, junction traces, plots.

Prints a summary (``--json``: the :func:`t1taichi.analysis.analyze` dict as one JSON object on
stdout); with ``-o DIR`` also writes the figures (PNG) and ``summary.json`` into DIR.
Definitions: ``docs/ANALYSIS.md``.

Examples
--------
::

    t1taichi analyze out/hex.h5                          # region "auto" = the 14 central cells
    t1taichi analyze out/hex.h5 --json > hex.json
    t1taichi analyze out/random.h5 --region active --flicker-window 2 -o out/random_analysis
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from t1taichi.analysis.regions import REGIONS
from t1taichi.analysis.t1stats import DEFAULT_FLICKER_WINDOW
from t1taichi.errors import InputError


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``analyze`` on the top-level subparsers."""
    parser = subparsers.add_parser(
        "analyze", help="strain tensors, T1 statistics and plots of a trajectory",
        description="Analyse an HDF5 trajectory (SPEC §5): Graner texture tensors M, U, V, P "
        "and the total strain from activation (eps_xx - eps_yy < 0: convergence-extension "
        "against the pull), raw and flicker-filtered T1 counts, the central T1 and tau_c, "
        "junction traces, tension/myosin/shape polarisation.")
    parser.add_argument("trajectory", type=Path, help="HDF5 trajectory ('t1taichi run')")
    parser.add_argument("--region", choices=REGIONS, default="auto",
                        help="cells to average over: central = active + buffer (14 cells "
                        "of the hexagonal inclusion), active, all; auto = central when "
                        "there are buffer cells, else active, else all [default auto]")
    parser.add_argument("--flicker-window", type=float, default=DEFAULT_FLICKER_WINDOW,
                        metavar="T", help="a T1 reversed within T t* is dropped together "
                        f"with its reversal [default {DEFAULT_FLICKER_WINDOW:g}]")
    parser.add_argument("--t-pull", type=float, default=None, metavar="T",
                        help="activation time (t*) [default: the file's protocol t_pull]")
    parser.add_argument("--every", type=int, default=1, metavar="N",
                        help="use every N-th frame (faster; links that live shorter than N "
                        "frames are missed) [default 1]")
    parser.add_argument("--json", action="store_true",
                        help="print the summary as one JSON object")
    parser.add_argument("-o", "--output", type=Path, default=None, metavar="DIR",
                        help="write the figures (PNG) and summary.json into DIR")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)
    return parser


class _Frames:
    """Every n-th frame of a trajectory, with its events and config (what run_analysis reads).

    The last frame is always included, so the end-of-run numbers do not depend on ``n``.
    """

    def __init__(self, traj, n: int):
        picks = list(range(0, len(traj), n))
        if len(traj) and picks[-1] != len(traj) - 1:
            picks.append(len(traj) - 1)
        self.traj, self.picks = traj, picks
        self.events, self.config = traj.events, traj.config

    def __len__(self) -> int:
        return len(self.picks)

    def __getitem__(self, i: int):
        return self.traj[self.picks[i]]


def _text(summary: dict) -> str:
    def f(x, spec=".4g"):
        return "n/a" if x is None else format(x, spec)

    s = summary
    lines = [
        f"region {s['region']} ({s['n_region_cells']} cells), {s['n_frames']} frames, "
        f"t = {f(s['t_start'])}..{f(s['t_end'])} t*, activation t_pull = {f(s['t_pull'])} t* "
        f"({s['t_pull_source']})",
        f"  eps_xx - eps_yy: {f(s['eps_xx_minus_yy'])} at the end, "
        f"{f(s['eps_xx_minus_yy_400'])} at t_pull + 400 t*",
        f"  T1s: {s['n_t1']} raw, {s['n_t1_filtered']} after the flicker filter "
        f"(window {f(s['flicker_window'])} t*); from activation {s['n_t1_active']} raw, "
        f"{s['n_t1_active_filtered']} filtered; {s['n_collapse']} collapses, "
        f"{s['n_backward']} backward splits",
        f"  first T1 after activation: {f(s['first_t1_time'])} t*",
    ]
    if s["central_t1"] is not None:
        lines.append(f"  central T1: first T1 is central: {'yes' if s['central_t1'] else 'no'}"
                     f"; tau_c = {f(s['tau_c'])} t*")
    pol = s["polarisation"]
    lines.append("  polarisation p (angle deg): " + ", ".join(
        f"{k} {f(v['p'], '.3f')} ({f(v['angle_deg'], '.0f')})" for k, v in pol.items()))
    lines.append(f"  V = DU/Dt + P residual at the end: {f(s['balance_residual'], '.2e')}")
    return "\n".join(lines)


def run(args) -> int:
    """Run ``t1taichi analyze``; returns the exit status."""
    from t1taichi.analysis.summary import run_analysis
    from t1taichi.io import open_trajectory

    if args.every < 1:
        raise InputError(f"--every {args.every}: expected an integer >= 1")
    if not (math.isfinite(args.flicker_window) and args.flicker_window >= 0):
        raise InputError(f"--flicker-window {args.flicker_window}: expected a number >= 0")
    if args.t_pull is not None and not math.isfinite(args.t_pull):
        raise InputError(f"--t-pull {args.t_pull}: expected a finite number")
    with open_trajectory(args.trajectory) as traj:
        frames = _Frames(traj, args.every)
        bar = None
        if not args.quiet:
            from t1taichi.progress import CountProgress

            bar = CountProgress("analyze", total=len(frames), unit="frame")
        try:
            analysis = run_analysis(frames, region=args.region, t_pull=args.t_pull,
                                    flicker_window=args.flicker_window,
                                    progress=None if bar is None else (lambda i, n: bar.update()))
        finally:
            if bar is not None:
                bar.close()
    summary = dict(analysis.summary, trajectory=str(args.trajectory))
    if args.output is not None:
        from t1taichi.plots.analysis_figs import write_analysis_figures

        paths = write_analysis_figures(analysis, args.output)
        out = args.output / "summary.json"
        summary["figures"] = [str(p) for p in paths]
        out.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
        summary["summary_json"] = str(out)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        print(_text(summary))
        for path in summary.get("figures", []):
            print(path)
    return 0
