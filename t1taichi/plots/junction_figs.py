"""Figures of the single-junction model: paper Fig. 1B, Fig. 1C, Fig. S1B and Fig. S1C.

Every figure is a :class:`matplotlib.figure.Figure` attached to an Agg canvas; pyplot is never
imported, so no window opens and no global figure state is touched.  :func:`write_figures`
writes all four as PNG and PDF.

Examples
--------
>>> import tempfile
>>> from t1taichi.plots.junction_figs import write_figures
>>> with tempfile.TemporaryDirectory() as d:
...     paths = write_figures(d)
>>> sorted(p.name for p in paths)[:2]
['fig1b_contraction_force.pdf', 'fig1b_contraction_force.png']
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

from t1taichi.config import JunctionParams
from t1taichi.junction import (
    barrier_length,
    contraction_force,
    fixed_points,
    m_eq,
    m_nullcline,
    simulate,
    simulate_batch,
    u_nullcline,
)
from t1taichi.plots.style import BASE_STYLE

__all__ = [
    "FIG1C_B",
    "FIGS1C_B",
    "FIGURES",
    "fig1b_contraction_force",
    "fig1c_barrier_traces",
    "figs1b_myosin_response",
    "figs1c_phase_plane",
    "save_figure",
    "write_figures",
]

#: Barrier stiffnesses of Fig. 1C (units of k).
FIG1C_B = (0.0, 0.05, 0.10, 0.15, 0.20, 0.25)
#: Barrier stiffnesses whose trajectories Fig. S1C shows (units of k).
FIGS1C_B = (0.0, 0.10, 0.20, 0.25)

_STYLE = {
    **BASE_STYLE,
    "lines.linewidth": 1.4,
    "xtick.top": True,
    "ytick.right": True,
    "savefig.dpi": 300,
    "pdf.fonttype": 42,
}

_PARAM_NOTE = r"$\alpha={alpha:g}$, $T^*={T_star:g}\,ka$, $k_0=2/T^*$, $m_0={m0:g}$"


def _new_figure(width: float = 3.6, height: float = 2.9) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _base(params: JunctionParams | None) -> JunctionParams:
    return JunctionParams() if params is None else params


def fig1b_contraction_force(params: JunctionParams | None = None, *, n: int = 301) -> Figure:
    """Fig. 1B: heat map of F_C(T_ext, β) with the F_C = 0 isoline and the Fig. 1C point.

    Parameters
    ----------
    params : JunctionParams, optional
        Myosin parameters (α, T*, k0, m0) and the marked point (``T_ext``, ``beta``); default
        ``JunctionParams()`` (T_ext = 0.5 k a, β = 2.5 k a).
    n : int
        Grid points per axis (T_ext ∈ [0, 1] k a, β ∈ [0, 3] k a).

    Returns
    -------
    matplotlib.figure.Figure
    """
    p = _base(params)
    T_ext = np.linspace(0.0, 1.0, n)
    beta = np.linspace(0.0, 3.0, n)
    FC = contraction_force(T_ext[None, :], beta[:, None], p)          # (n_beta, n_T)
    with matplotlib.rc_context(_STYLE):
        fig = _new_figure(3.6, 2.9)
        ax = fig.add_subplot()
        lim = max(abs(FC.min()), abs(FC.max()))
        norm = TwoSlopeNorm(vcenter=0.0, vmin=min(FC.min(), -1e-9), vmax=max(FC.max(), 1e-9))
        mesh = ax.pcolormesh(T_ext, beta, FC, cmap="RdBu_r", norm=norm, shading="auto",
                             rasterized=True)
        levels = [v for v in np.arange(-1.25, 1.26, 0.25) if abs(v) > 1e-12 and abs(v) < lim]
        cs = ax.contour(T_ext, beta, FC, levels=levels, colors="0.25", linewidths=0.5)
        ax.clabel(cs, fmt="%.2f", fontsize=6, inline_spacing=2)
        ax.contour(T_ext, beta, FC, levels=[0.0], colors="black", linewidths=2.2)
        ax.axvline(p.T_star, color="0.35", lw=0.7, ls=":")
        ax.text(p.T_star + 0.01, 0.06, r"$T^*$", color="0.25", fontsize=8)
        fc0 = float(contraction_force(p.T_ext, p.beta, p))
        ax.plot([p.T_ext], [p.beta], "o", color="black", ms=5, mec="white", mew=0.8)
        ax.annotate(rf"$F_\mathrm{{C}}={fc0:.4f}\,ka$", (p.T_ext, p.beta),
                    xytext=(6, 6), textcoords="offset points", fontsize=7.5)
        ax.text(0.97, 0.04, r"$F_\mathrm{C}=0$ (thick): $\beta=\beta_\mathrm{c}$",
                transform=ax.transAxes, ha="right", fontsize=7)
        ax.set_xlabel(r"external tension $T_\mathrm{ext}$ ($ka$)")
        ax.set_ylabel(r"activity $\beta$ ($ka$)")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 3)
        cb = fig.colorbar(mesh, ax=ax, pad=0.02)
        cb.set_label(r"contraction force $F_\mathrm{C}$ ($ka$)")
        ax.set_title(_PARAM_NOTE.format(alpha=p.alpha, T_star=p.T_star, m0=p.m0), fontsize=7.5)
    return fig


def fig1c_barrier_traces(params: JunctionParams | None = None, B_values: Sequence[float] =
                         FIG1C_B, *, t_end: float = 200.0) -> Figure:
    """Fig. 1C: junction length l(t) for several barrier stiffnesses B, inset m(t).

    The junction starts at l = l0 = a with m = ``m_init`` = m0 (the default), so the active
    tension starts at zero: T_ext stretches the junction first, and it contracts only once
    myosin has risen towards m_eq, after ≈ τ_m (the "initial elongation" of the paper).

    Parameters
    ----------
    params : JunctionParams, optional
        Base parameters (default: T_ext = 0.5 k a, β = 2.5 k a, τ_v = τ_m = 10 t*).
    B_values : sequence of float
        Barrier stiffnesses (k).
    t_end : float
        Time shown (t*).

    Returns
    -------
    matplotlib.figure.Figure
    """
    p = _base(params)
    t = np.union1d(np.linspace(0.0, 10.0, 501), np.linspace(10.0, t_end, 1001))
    batch = simulate_batch(p, {"B": np.asarray(B_values, dtype=float)}, t_end, t_eval=t)
    fc = float(contraction_force(p.T_ext, p.beta, p))
    me = float(m_eq(p.T_ext, p))
    with matplotlib.rc_context(_STYLE):
        fig = _new_figure(3.6, 2.9)
        ax = fig.add_subplot()
        cmap = matplotlib.colormaps["viridis"]
        colors = [cmap(x) for x in np.linspace(0.0, 0.85, len(B_values))]
        inset = ax.inset_axes([0.60, 0.56, 0.37, 0.40])
        for i, B in enumerate(B_values):
            l, m = batch.l[i], batch.m[i]
            tt, ll, mm = t, l, m
            if batch.collapsed[i]:                  # end the curve exactly at l = 0
                keep = t < batch.t_collapse[i]
                tt = np.append(t[keep], batch.t_collapse[i])
                ll = np.append(l[keep], 0.0)
                mm = np.append(m[keep], batch.m_final[i])
            label = rf"$B={B:.2f}\,k$" + ("" if batch.collapsed[i] else " (no T1)")
            ax.plot(tt, ll, color=colors[i], label=label)
            inset.plot(tt, mm, color=colors[i], lw=1.0)
            if batch.collapsed[i]:
                ax.plot(batch.t_collapse[i], 0.0, "x", color=colors[i], ms=5, mew=1.2)
            else:
                leq = barrier_length(p.replace(B=float(B)))
                ax.axhline(leq, color=colors[i], lw=0.7, ls="--")
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_xlim(0, t_end)
        ax.set_ylim(-0.05, None)
        ax.set_xlabel(r"time $t$ ($t^*=\zeta/k$)")
        ax.set_ylabel(r"junction length $l$ ($a$)")
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 0.17), ncol=2, handlelength=1.2,
                  columnspacing=0.8, title=rf"$F_\mathrm{{C}}/a={fc:.4f}\,k$;  $\times$: T1 "
                  r"($l=0$);  dashed: $l_\mathrm{eq}$", title_fontsize=6.5)
        inset.axhline(me, color="black", lw=0.8, ls="--", zorder=5)
        inset.text(t_end * 0.97, me - 0.03, r"$m_\mathrm{eq}$", ha="right", va="top",
                   fontsize=7)
        inset.plot([0.0], [p.m_init], "o", color="0.4", ms=3, zorder=6, clip_on=False)
        inset.annotate(r"$m(0)=m_0$", (0.0, p.m_init), xytext=(6, -2), textcoords="offset points",
                       fontsize=6, va="center")
        inset.set_xlim(0, t_end)
        inset.set_xlabel(r"$t$ ($t^*$)", fontsize=7, labelpad=1)
        inset.set_ylabel(r"myosin $m$", fontsize=7, labelpad=1)
        inset.tick_params(labelsize=6, pad=1.5)
        ax.set_title(rf"$T_\mathrm{{ext}}={p.T_ext:g}\,ka$, $\beta={p.beta:g}\,ka$, "
                     rf"$\tau_\mathrm{{v}}={p.tau_v:g}\,t^*$, $\tau_\mathrm{{m}}={p.tau_m:g}\,t^*$",
                     fontsize=7.5)
    return fig


def figs1b_myosin_response(params: JunctionParams | None = None) -> Figure:
    """Fig. S1B: the myosin–tension response m_eq(T) = 1/F(T).

    Parameters
    ----------
    params : JunctionParams, optional
        Myosin parameters (α, T*, k0, m0).

    Returns
    -------
    matplotlib.figure.Figure
    """
    p = _base(params)
    T = np.linspace(-0.2, 1.0, 600)
    with matplotlib.rc_context(_STYLE):
        fig = _new_figure(3.4, 2.6)
        ax = fig.add_subplot()
        ax.plot(T, m_eq(T, p), color="tab:green", lw=1.8,
                label=r"$m_\mathrm{eq}=1/F(T)$")
        ax.axhline(1.0 / p.alpha, color="0.4", lw=0.7, ls="--", label=r"$1/\alpha$")
        ax.axhline(p.m0, color="0.4", lw=0.7, ls=":", label=r"$m_0$")
        ax.axvline(p.T_star, color="tab:red", lw=0.8, ls="-.", label=r"$T^*$")
        ax.plot([p.T_star], [float(m_eq(p.T_star, p))], "o", color="tab:red", ms=4)
        me = float(m_eq(p.T_ext, p))
        ax.plot([p.T_ext], [me], "s", color="black", mfc="white", ms=4.5,
                label=rf"$m_\mathrm{{eq}}({p.T_ext:g}\,ka)={me:.4f}$")
        ax.set_xlim(T[0], T[-1])
        ax.set_ylim(0, 1.08 / p.alpha)
        ax.set_xlabel(r"tension $T$ ($ka$)")
        ax.set_ylabel(r"steady myosin $m_\mathrm{eq}$")
        ax.legend(loc="lower right", fontsize=7, frameon=True,
                  facecolor="white", edgecolor="none", framealpha=1.0)
        ax.set_title(r"$F(T)=\alpha+e^{-k_0(T-T^*)}$; "
                     + _PARAM_NOTE.format(alpha=p.alpha, T_star=p.T_star, m0=p.m0),
                     fontsize=7)
    return fig


def _arrow_along(ax, x, y, color, n_arrows=3):
    """Direction arrows on a polyline at equal arc-length fractions."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 3:
        return
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    for frac in np.linspace(0.15, 0.75, n_arrows):
        j = int(np.searchsorted(s, frac * s[-1]))
        j = min(max(j, 1), x.size - 2)
        ax.annotate("", xy=(x[j + 1], y[j + 1]), xytext=(x[j], y[j]),
                    arrowprops={"arrowstyle": "-|>", "color": color, "lw": 0.9,
                                "mutation_scale": 9, "shrinkA": 0, "shrinkB": 0})


def _phase_plane_layers(ax, p: JunctionParams, m: np.ndarray, runs, *, arrows: bool,
                        labels: bool) -> None:
    """Nullclines, trajectories and fixed points of Fig. S1C on one axes."""
    fc = float(contraction_force(p.T_ext, p.beta, p))
    p0 = p.replace(B=0.0)
    pB = p.replace(B=max(fc, 1e-3))      # any B > 0: the section nullclines do not depend on B
    lab = (lambda text: text) if labels else (lambda text: None)
    ax.plot(u_nullcline(m, p0), m, color="black", lw=1.2, label=lab(r"$\dot u=0$, $B=0$"))
    ax.plot(m_nullcline(m, p0), m, color="tab:green", lw=1.2,
            label=lab(r"$\dot m=0$, $B=0$"))
    ax.plot(u_nullcline(m, pB), m, color="black", lw=1.0, ls="--",
            label=lab(r"$\dot u=0$, $B>0$, at $l=l_\mathrm{eq}$"))
    ax.plot(m_nullcline(m, pB), m, color="tab:green", lw=1.0, ls="--",
            label=lab(r"$\dot m=0$, $B>0$, at $l=l_\mathrm{eq}$"))
    for B, color, r in runs:
        ax.plot(r.u, r.m, color=color, lw=1.0, label=lab(rf"trajectory, $B={B:.2f}\,k$"))
        if arrows:
            _arrow_along(ax, r.u, r.m, color)
        if r.collapsed:
            ax.plot(r.u[-1], r.m[-1], "x", color=color, ms=5, mew=1.2, zorder=6)
    for fp in fixed_points(p0) + fixed_points(pB):
        marker = "o" if fp.name.startswith("G0") else "s"
        ax.plot(fp.u, fp.m, marker, color="black", ms=5.5, zorder=7,
                mfc="black" if fp.stable else "white")
        if not labels:
            offset = (-16, 5) if fp.name.startswith("G0") else (5, -10)
            ax.annotate(fp.name, (fp.u, fp.m), xytext=offset, textcoords="offset points",
                        fontsize=8, fontweight="bold")


def figs1c_phase_plane(params: JunctionParams | None = None, B_values: Sequence[float] =
                       FIGS1C_B, *, t_end: float = 400.0) -> Figure:
    """Fig. S1C: trajectories in the (u = l − l0, m) plane, nullclines, fixed points G0 and GB.

    B = 0: (u, m) is a closed system; its u-nullcline (black) and m-nullcline (green) are solid
    and cross at G0 (circle).  B > 0: the tension also depends on l through B (l − a), so the
    nullclines are drawn (dashed) in the section l = l_eq, the plane through the only fixed
    point GB = (0, m_eq) (square); in that section B (l − a) = −F_C, so these nullclines are the
    same for every B > 0.  The trajectories are projections of the full (l, l0, m) solutions
    onto (u, m), started at (l, l0, m) = (a, a, m0) (grey dot); for B > 0 they cross the dashed
    nullclines wherever l ≠ l_eq.  Collapsing trajectories end at the T1 (×).  Filled markers:
    stable fixed points.  The right panel zooms on the fixed points.

    Parameters
    ----------
    params : JunctionParams, optional
        Base parameters (default: those of Fig. 1C).
    B_values : sequence of float
        Barrier stiffnesses of the trajectories (k).
    t_end : float
        Integration time (t*); long enough for the B > F_C/a trajectories to reach GB.

    Returns
    -------
    matplotlib.figure.Figure
    """
    p = _base(params)
    cmap = matplotlib.colormaps["viridis"]
    colors = [cmap(x) for x in np.linspace(0.0, 0.85, len(B_values))]
    # Dense sampling of the fast initial transient (myosin first drops within ~1 t*).
    t_out = np.union1d(np.linspace(0.0, 10.0, 2001), np.linspace(10.0, t_end, 4001))
    runs = [(B, c, simulate(p.replace(B=float(B)), t_end, t_eval=t_out))
            for B, c in zip(B_values, colors, strict=True)]
    m_top = min(0.995, 0.995 / p.alpha)
    with matplotlib.rc_context(_STYLE):
        fig = _new_figure(6.4, 3.5)
        ax, zoom = fig.subplots(1, 2, width_ratios=[1.25, 1.0])
        _phase_plane_layers(ax, p, np.linspace(1e-4, m_top, 2000), runs, arrows=True,
                            labels=True)
        ax.plot(p.l_init - p.l0_init, p.m_init, "o", color="0.45", ms=4, zorder=6,
                label=r"start $(l, l_0, m)=(a, a, m_0)$")
        u_all = np.concatenate([r.u for _, _, r in runs])
        ax.set_xlim(min(-0.5, u_all.min() - 0.05), max(1.0, u_all.max() + 0.1))
        ax.set_ylim(0.0, m_top)
        ax.set_xlabel(r"Maxwell extension $u=l-l_0$ ($a$)")
        ax.set_ylabel(r"myosin $m$")
        ax.set_title("(i) full view", fontsize=8, loc="left")
        fps = fixed_points(p.replace(B=0.0)) + [fixed_points(p.replace(B=1.0))[0]]
        uf = np.array([fp.u for fp in fps])
        mf = np.array([fp.m for fp in fps])
        du = max(0.08, 0.3 * np.ptp(uf))
        dm = max(0.02, 0.8 * np.ptp(mf))
        _phase_plane_layers(zoom, p, np.linspace(mf.min() - dm, mf.max() + dm, 400), runs,
                            arrows=False, labels=False)
        zoom.set_xlim(uf.min() - du, uf.max() + du)
        zoom.set_ylim(mf.min() - dm, mf.max() + dm)
        zoom.set_xlabel(r"$u=l-l_0$ ($a$)")
        zoom.set_title("(ii) near the fixed points", fontsize=8, loc="left")
        (x0, x1), (y0, y1) = zoom.get_xlim(), zoom.get_ylim()
        ax.indicate_inset([x0, y0, x1 - x0, y1 - y0], edgecolor="0.4", lw=0.6)
        ax.annotate("(ii)", (x0, y1), xytext=(0, 2), textcoords="offset points", fontsize=7,
                    color="0.3", va="bottom")
        fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=3,
                   fontsize=6.8, handlelength=1.8, columnspacing=1.2)
        fig.suptitle(rf"$T_\mathrm{{ext}}={p.T_ext:g}\,ka$, $\beta={p.beta:g}\,ka$, "
                     rf"$\tau_\mathrm{{v}}={p.tau_v:g}\,t^*$, "
                     rf"$\tau_\mathrm{{m}}={p.tau_m:g}\,t^*$", fontsize=8)
    return fig


def save_figure(fig: Figure, stem: str | Path) -> list[Path]:
    """Write ``fig`` as ``stem.png`` (300 dpi) and ``stem.pdf``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    stem : str or Path
        Output path without suffix; its folder must exist.

    Returns
    -------
    list of Path
        The PNG and PDF paths.
    """
    stem = Path(stem)
    out = []
    with matplotlib.rc_context(_STYLE):
        for suffix in (".png", ".pdf"):
            path = stem.with_suffix(suffix)
            fig.savefig(path)
            out.append(path)
    return out


#: File stems and the functions that draw them, in paper order.
FIGURES: dict[str, Callable[[JunctionParams | None], Figure]] = {
    "fig1b_contraction_force": fig1b_contraction_force,
    "fig1c_barrier_traces": fig1c_barrier_traces,
    "figS1b_myosin_response": figs1b_myosin_response,
    "figS1c_phase_plane": figs1c_phase_plane,
}


def write_figures(outdir: str | Path, params: JunctionParams | None = None, *,
                  progress: Callable[[str], None] | None = None) -> list[Path]:
    """Draw the four single-junction figures and write each as PNG and PDF into ``outdir``.

    Parameters
    ----------
    outdir : str or Path
        Output folder (created if missing).
    params : JunctionParams, optional
        Base parameters; default ``JunctionParams()`` (the paper's Fig. 1 values).
    progress : callable, optional
        Called with a short message before each figure.

    Returns
    -------
    list of Path
        The eight files written, PNG then PDF for each figure in paper order.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, draw in FIGURES.items():
        if progress is not None:
            progress(f"drawing {stem}")
        paths += save_figure(draw(params), outdir / stem)
    return paths
