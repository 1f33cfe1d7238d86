"""Figures of a trajectory analysis (paper Fig. 3B–D, Fig. 6B, Fig. 6D, Figs. S3/S5 style).

Every figure is a :class:`matplotlib.figure.Figure` on an Agg canvas; pyplot is never imported,
so no window opens.  :func:`write_analysis_figures` draws all that apply to an
:class:`t1taichi.analysis.Analysis` and saves them as PNG.

Examples
--------
>>> from t1taichi.analysis import run_analysis                         # doctest: +SKIP
>>> paths = write_analysis_figures(run_analysis(traj), "out/hex_analysis")   # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from t1taichi.analysis.polarity import polarisation
from t1taichi.analysis.t1stats import orientation_histogram, t1_orientations
from t1taichi.plots.style import BASE_STYLE

__all__ = [
    "FIGURE_STEMS",
    "fig_junction_traces",
    "fig_polarisation",
    "fig_strain_traces",
    "fig_t1_polar",
    "write_analysis_figures",
]

_STYLE = BASE_STYLE
#: Paper colours: appearing junctions blue, disappearing red (Figs. 3D, 6B).
_LOST, _NEW = "tab:red", "tab:blue"
_COMPONENTS = (("xx", 0, 0, "tab:red"), ("yy", 1, 1, "tab:blue"), ("xy", 0, 1, "0.4"))
#: File stems written by :func:`write_analysis_figures`.
FIGURE_STEMS = ("strain_traces", "t1_polar", "junction_traces", "polarisation")


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def fig_strain_traces(series, t_pull: float) -> Figure:
    """U, ε_tot = ∫V and ∫P against time since activation, xx/yy/xy (paper Figs. S3, S5).

    U is drawn over the whole run (its reference is the first frame); the integrals from
    activation on.

    Parameters
    ----------
    series : TextureSeries
    t_pull : float
        Activation time, t*.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = series.t - t_pull
    before = t < 0                     # the integrals run from activation: not drawn before it
    panels = ((series.U, r"$\hat{U}$ (statistical strain)", None),
              (series.eps_tot, r"$\hat{\varepsilon}^{tot}=\int\hat{V}\,dt$", before),
              (series.int_P, r"$\int\hat{P}\,dt$ (plastic)", before))
    with matplotlib.rc_context(_STYLE):
        fig = _figure(7.5, 2.5)
        axes = fig.subplots(1, 3, sharex=True)
        for ax, (arr, title, hide) in zip(axes, panels, strict=True):
            for name, i, j, colour in _COMPONENTS:
                y = arr[:, i, j] if hide is None else np.where(hide, np.nan, arr[:, i, j])
                ax.plot(t, y, color=colour, label=name)
            ax.axhline(0.0, color="0.7", lw=0.6)
            ax.axvline(0.0, color="0.7", lw=0.6, ls=":")
            ax.set_title(title)
            ax.set_xlabel(r"$t - t_{pull}$ ($t^*$)")
        axes[0].legend(loc="best")
    return fig


def fig_t1_polar(t1s, which: str = "junction", n_bins: int = 18, title: str | None = None
                 ) -> Figure:
    """Polar histogram of lost vs new junction (or link) orientations (paper Figs. 3D, 6B).

    Orientations are axial (θ ≡ θ + π), so each bin is drawn twice, opposite each other.

    Parameters
    ----------
    t1s : (n,) EVENT_DTYPE
        Forward T1s (e.g. the filtered ones after activation).
    which : {"junction", "link"}
    n_bins : int
        Bins over [0, π).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    lost, new = t1_orientations(t1s, which)
    centres, c_lost = orientation_histogram(lost, n_bins)
    _, c_new = orientation_histogram(new, n_bins)
    width = np.pi / n_bins
    with matplotlib.rc_context(_STYLE):
        fig = _figure(3.4, 3.4)
        ax = fig.add_subplot(projection="polar")
        for counts, colour, label in ((c_lost, _LOST, f"disappearing {which}s"),
                                      (c_new, _NEW, f"appearing {which}s")):
            theta = np.concatenate([centres, centres + np.pi])
            ax.bar(theta, np.concatenate([counts, counts]), width=width, color=colour,
                   alpha=0.55, edgecolor=colour, label=label)
        ax.set_title(title or f"T1 orientations (n = {len(lost)})")
        ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.22), ncol=2)
    return fig


def fig_junction_traces(inclusion, t_pull: float, t1_time: float | None = None) -> Figure:
    """Central junction through the T1 and the mean of the four shoulders (paper Fig. 3B–C).

    Parameters
    ----------
    inclusion : InclusionTraces
    t_pull : float
        Activation time, t*.
    t1_time : float, optional
        Absolute time of the central T1 (t*), drawn as a vertical line.

    Returns
    -------
    matplotlib.figure.Figure
    """
    c = inclusion.through_t1()
    s = inclusion.shoulder_stats()
    t = c["t"] - t_pull
    with matplotlib.rc_context(_STYLE):
        fig = _figure(7.0, 2.7)
        ax_c, ax_s = fig.subplots(1, 2, sharex=True)
        ax_c.plot(t, c["myosin"][:, 0], color="tab:green", label="$m$ (side 1)")
        ax_c.plot(t, c["myosin"][:, 1], color="tab:green", ls="--", label="$m$ (side 2)")
        ax_c.plot(t, c["tension"], color="tab:red", label="$T$")
        ax_c.plot(t, c["length"], color="black", label="$l$")
        ax_c.plot(t, c["l0"], color="tab:blue", label="$l_0$")
        ax_c.set_title("central junction (new junction after the T1)")
        for key, colour, label in (("tension", "tab:red", "$T$"), ("length", "black", "$l$"),
                                   ("l0", "tab:blue", "$l_0$")):
            mean, std = s[f"{key}_mean"], s[f"{key}_std"]
            ax_s.plot(t, mean, color=colour, label=label)
            ax_s.fill_between(t, mean - std, mean + std, color=colour, alpha=0.2, lw=0)
        for side, ls, label in ((0, "-", "$m$ (central cell)"), (1, "--", "$m$ (end cell)")):
            mean, std = s["myosin_mean"][:, side], s["myosin_std"][:, side]
            ax_s.plot(t, mean, color="tab:green", ls=ls, label=label)
            ax_s.fill_between(t, mean - std, mean + std, color="tab:green", alpha=0.15, lw=0)
        ax_s.set_title("shoulder junctions (mean ± s.d. of 4)")
        for ax in (ax_c, ax_s):
            if t1_time is not None:
                ax.axvline(t1_time - t_pull, color="0.5", lw=0.8)
            ax.set_xlabel(r"$t - t_{pull}$ ($t^*$)")
            ax.legend(loc="best", fontsize=6.5)
    return fig


def fig_polarisation(polarity: dict, series, t_pull: float) -> Figure:
    """Polarisation p and angle of the tension, myosin and shape tensors over time (Fig. 6D).

    Parameters
    ----------
    polarity : dict
        ``t``, ``tension``, ``myosin``, ``shape`` (n, 2, 2) (``Analysis.polarity``).
    series : TextureSeries
        For the link texture M.
    t_pull : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = polarity["t"] - t_pull
    curves = (("tension", polarity["tension"], "tab:red"),
              ("myosin", polarity["myosin"], "tab:green"),
              ("cell shape", polarity["shape"], "black"),
              ("link texture M", series.M, "0.55"))
    with matplotlib.rc_context(_STYLE):
        fig = _figure(7.0, 2.6)
        ax_p, ax_a = fig.subplots(1, 2, sharex=True)
        for label, S, colour in curves:
            pol = polarisation(S)
            ax_p.plot(t, pol.p, color=colour, label=label)
            ax_a.plot(t, np.degrees(pol.angle), color=colour, ls="none", marker=".", ms=2)
        ax_p.set_ylabel(r"$p=(\lambda_L-\lambda_S)/(\lambda_L+\lambda_S)$")
        ax_a.set_ylabel("angle of $\\lambda_L$ (deg)")
        ax_a.set_ylim(0, 180)
        ax_a.set_yticks([0, 45, 90, 135, 180])
        for ax in (ax_p, ax_a):
            ax.set_xlabel(r"$t - t_{pull}$ ($t^*$)")
        ax_p.legend(loc="best")
    return fig


def write_analysis_figures(analysis, outdir) -> list[Path]:
    """Draw and save (PNG) every analysis figure that applies.

    Parameters
    ----------
    analysis : Analysis
        From :func:`t1taichi.analysis.run_analysis`.
    outdir : str or Path
        Created if missing.

    Returns
    -------
    list of Path
        ``strain_traces.png``, ``t1_polar.png``, ``polarisation.png`` and, for a hexagonal
        inclusion, ``junction_traces.png``.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    t_pull = analysis.t_pull
    kept = analysis.flicker.events
    after = kept[kept["t"] >= t_pull]
    figures = {
        "strain_traces": fig_strain_traces(analysis.texture, t_pull),
        "t1_polar": fig_t1_polar(after, title=f"T1s after activation (filtered, n = "
                                 f"{len(after)})"),
        "polarisation": fig_polarisation(analysis.polarity, analysis.texture, t_pull),
    }
    if analysis.inclusion is not None:
        tau = analysis.summary.get("tau_c")
        figures["junction_traces"] = fig_junction_traces(
            analysis.inclusion, t_pull, None if tau is None else t_pull + tau)
    paths = []
    with matplotlib.rc_context(_STYLE):
        for stem in FIGURE_STEMS:
            if stem in figures:
                path = outdir / f"{stem}.png"
                figures[stem].savefig(path)
                paths.append(path)
    return paths
