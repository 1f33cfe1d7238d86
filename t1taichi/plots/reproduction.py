"""Figures of the paper's parameter scans, drawn from aggregated sweep tables (Figs. 4–7).

The demos ``demos/fig4_probability.py``, ``demos/fig5_robustness.py`` and
``demos/fig67_random.py`` run a sweep, aggregate it over seeds
(:func:`t1taichi.sweep.aggregate.aggregate`; :mod:`t1taichi.sweep.reproduction`) and draw
it here in the style of the paper's figures (:func:`fig_probability`,
:func:`fig_robustness`, :func:`fig_random`).  The aggregate rows may hold native values or
the strings of a CSV read back.  docs/REPRODUCTION.md shows the results.

Every figure is a :class:`matplotlib.figure.Figure` on an Agg canvas; pyplot is never imported.

Examples
--------
>>> from t1taichi.sweep.aggregate import aggregate                        # doctest: +SKIP
>>> from t1taichi.sweep.table import read_table                           # doctest: +SKIP
>>> rows = read_table("out/demos/fig4/results.csv")                       # doctest: +SKIP
>>> agg = aggregate(rows, ["model.f_pull", "model.beta"])                 # doctest: +SKIP
>>> fig_probability(agg).savefig("fig4.png")                              # doctest: +SKIP
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from t1taichi.plots.style import BASE_STYLE
from t1taichi.sweep.table import cell_float

__all__ = ["draw_tissue", "fig_probability", "fig_random", "fig_robustness"]


# --- drawing helpers ---------------------------------------------------------------------------
def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _edges(values, log: bool) -> np.ndarray:
    """Cell edges around sorted grid values: midpoints (geometric on a log axis)."""
    v = np.log(values) if log else np.asarray(values, dtype=np.float64)
    if len(v) == 1:
        e = np.array([v[0] - 0.5, v[0] + 0.5]) if not log else np.array([v[0] - 0.35,
                                                                          v[0] + 0.35])
        if not log and values[0] != 0:
            e = np.array([v[0] * 0.9, v[0] * 1.1]) if v[0] > 0 else e
    else:
        mid = 0.5 * (v[1:] + v[:-1])
        e = np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])
    return np.exp(e) if log else e


def _grid(agg: Sequence[dict], x: str, y: str, column: str):
    """(xs, ys, Z) with Z[j, i] the column's value at (xs[i], ys[j]); NaN where absent."""
    xs = sorted({r[x] for r in agg})
    ys = sorted({r[y] for r in agg})
    Z = np.full((len(ys), len(xs)), np.nan)
    for r in agg:
        Z[ys.index(r[y]), xs.index(r[x])] = cell_float(r.get(column))
    return np.asarray(xs), np.asarray(ys), Z


def _heatmap(ax, agg, x, y, column, *, cmap, vmin=None, vmax=None, log=False, text=None,
             mask=None, label=""):
    """pcolormesh of a column over the (x, y) grid, with optional per-cell text."""
    xs, ys, Z = _grid(agg, x, y, column)
    if mask is not None:
        Z = np.where(mask(xs, ys), Z, np.nan)
    cm = matplotlib.colormaps[cmap].with_extremes(bad="0.88")
    mesh = ax.pcolormesh(_edges(xs, log), _edges(ys, log), np.ma.masked_invalid(Z), cmap=cm,
                         vmin=vmin, vmax=vmax, shading="flat")
    if log:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xticks(xs)
    ax.set_yticks(ys)
    ax.set_xticklabels([f"{v:g}" for v in xs])
    ax.set_yticklabels([f"{v:g}" for v in ys])
    ax.minorticks_off()
    if text is not None:
        for r in agg:
            s = text(r)
            if not s:
                continue
            z = Z[list(ys).index(r[y]), list(xs).index(r[x])]
            dark = False
            if math.isfinite(z):   # white text on dark cells
                red, green, blue, _ = cm(mesh.norm(z))
                dark = 0.299 * red + 0.587 * green + 0.114 * blue < 0.5
            ax.text(r[x], r[y], s, ha="center", va="center", fontsize=5.5,
                    color="w" if dark else "k")
    bar = ax.figure.colorbar(mesh, ax=ax, shrink=0.9, pad=0.02)
    bar.set_label(label)
    return xs, ys, Z


_X_LABEL = {"model.f_pull": r"$f_{pull}$ ($f^*$)", "model.beta": r"$\beta$ ($f^*$)",
            "model.tau_v": r"$\tau_v$ ($t^*$)", "model.tau_m": r"$\tau_m$ ($t^*$)"}


def _label(key: str) -> str:
    return _X_LABEL.get(key, key)


def _k_of_n(num: str, den: str = "n_ok"):
    def text(r):
        n = int(cell_float(r.get(den)) or 0)
        return f"{int(cell_float(r.get(num)))}/{n}" if n else ""
    return text


def _lines(ax, agg, x, series, column, *, colors, label_fmt, log=False, min_n=1,
           count=None, keep=None):
    """One line per value of ``series``: column mean against x with its interval."""
    for i, s in enumerate(sorted({r[series] for r in agg})):
        pts = sorted((r for r in agg if r[series] == s), key=lambda r: r[x])
        if keep is not None:
            pts = [r for r in pts if keep(r)]
        if count is not None:
            pts = [r for r in pts if cell_float(r.get(count)) >= min_n]
        if not pts:
            continue
        xv = np.array([r[x] for r in pts])
        m = np.array([cell_float(r[f"{column}_mean"]) for r in pts])
        lo = np.array([cell_float(r[f"{column}_lo"]) for r in pts])
        hi = np.array([cell_float(r[f"{column}_hi"]) for r in pts])
        c = colors[i % len(colors)]
        ax.errorbar(xv, m, yerr=[np.clip(m - lo, 0, None), np.clip(hi - m, 0, None)],
                    color=c, marker="o", ms=3, capsize=2, lw=1.1, label=label_fmt(s))
    if log:
        ax.set_xscale("log")
        _plain_log_ticks(ax.xaxis, sorted({r[x] for r in agg}))


def _plain_log_ticks(axis, values=None) -> None:
    """Log axis labelled with plain numbers (the grid values when given), no minor labels."""
    from matplotlib.ticker import (
        FixedLocator,
        LogLocator,
        NullFormatter,
        NullLocator,
        ScalarFormatter,
    )

    if values is not None:
        axis.set_major_locator(FixedLocator(values))
        axis.set_minor_locator(NullLocator())
    else:
        axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    fmt = ScalarFormatter()
    fmt.set_scientific(False)
    axis.set_major_formatter(fmt)
    axis.set_minor_formatter(NullFormatter())


def _suptitle(fig, title: str) -> None:
    import textwrap

    width = int(fig.get_figwidth() * 15)   # characters per line at 8.5 pt
    fig.suptitle(textwrap.fill(title, width), fontsize=8.5)


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=6.5)


def _colors(n: int):
    cmap = matplotlib.colormaps["viridis"]
    return [cmap(v) for v in np.linspace(0.0, 0.9, max(n, 1))]


# --- Fig. 4: the hexagonal inclusion over (f_pull, beta) ----------------------------------------
def fig_probability(agg: Sequence[dict], x: str = "model.f_pull", y: str = "model.beta",
                    min_p_tau: float = 0.25, eps_label: str = "at 400 $t^*$",
                    title: str | None = None) -> Figure:
    """Paper Fig. 4: P(central T1), P(any T1), ε_xx − ε_yy and τ_c over (f_pull, β).

    Panels: **A** P(central T1) heat map (cell text: central/ok runs) with the 50 % contour
    of P(any T1) in red, as the paper's; **A′** P(any T1); **B** mean ε_xx − ε_yy against
    f_pull, one line per β, with bootstrap intervals; **C** mean τ_c where P(central) ≥
    ``min_p_tau`` (the paper's 25 % rule), grey elsewhere.

    Parameters
    ----------
    agg : sequence of dict
        :func:`~t1taichi.sweep.aggregate.aggregate` rows over ``x`` and ``y``.
    x, y : str
        Grid columns on the horizontal and vertical axes.
    min_p_tau : float
        Points with a smaller P(central T1) get no τ_c colour.
    eps_label : str
        When the aggregated ε was taken (axis label of panel B).
    title : str, optional
        Figure title (e.g. the size of the run).

    Returns
    -------
    matplotlib.figure.Figure
    """
    with matplotlib.rc_context(BASE_STYLE):
        fig = _figure(13.0, 3.1)
        axes = fig.subplots(1, 4)
        xs, ys, _ = _heatmap(axes[0], agg, x, y, "p_central", cmap="Blues", vmin=0, vmax=1,
                             text=_k_of_n("n_central"), label="P(central T1)")
        _, _, Pany = _grid(agg, x, y, "p_any_t1")
        if len(xs) > 1 and len(ys) > 1 and np.nanmin(Pany) < 0.5 < np.nanmax(Pany):
            axes[0].contour(xs, ys, np.nan_to_num(Pany, nan=0.0), levels=[0.5],
                            colors="tab:red", linewidths=1.4)
        axes[0].set_title("A  P(central T1); red: P(any T1) = 50 %")
        _heatmap(axes[1], agg, x, y, "p_any_t1", cmap="Greens", vmin=0, vmax=1,
                 text=_k_of_n("n_any_t1"), label="P(any T1)")
        axes[1].set_title("A′  P(any T1)")
        betas = sorted({r[y] for r in agg})
        _lines(axes[2], agg, x, y, "eps", colors=_colors(len(betas)),
               label_fmt=lambda b: rf"$\beta$ = {b:g}", count="eps_n")
        axes[2].axhline(0.0, color="0.6", lw=0.6)
        axes[2].set_xlabel(_label(x))
        axes[2].set_ylabel(r"$\varepsilon^{tot}_{xx}-\varepsilon^{tot}_{yy}$ " + eps_label)
        axes[2].set_title("B  convergence–extension (mean, 95 % CI)")
        _legend(axes[2])
        tau = [cell_float(r["tau_c_mean"]) for r in agg
               if cell_float(r["p_central"]) >= min_p_tau]
        finite = [v for v in tau if math.isfinite(v)]
        _heatmap(axes[3], agg, x, y, "tau_c_mean", cmap="magma_r",
                 vmin=min(finite) if finite else None, vmax=max(finite) if finite else None,
                 text=lambda r: (f"{cell_float(r['tau_c_mean']):.0f}"
                                 if cell_float(r["p_central"]) >= min_p_tau
                                 and math.isfinite(cell_float(r["tau_c_mean"])) else ""),
                 mask=_p_mask(agg, x, y, min_p_tau), label=r"$\tau_c$ ($t^*$)")
        axes[3].set_title(rf"C  $\tau_c$ where P(central) $\geq$ {min_p_tau:g}")
        for ax in (axes[0], axes[1], axes[3]):
            ax.set_xlabel(_label(x))
            ax.set_ylabel(_label(y))
        if title:
            _suptitle(fig, title)
    return fig


def _p_mask(agg, x, y, min_p):
    _, _, P = _grid(agg, x, y, "p_central")

    def mask(xs, ys):
        return np.nan_to_num(P, nan=0.0) >= min_p
    return mask


# --- Fig. 5: robustness over (tau_v, tau_m) ----------------------------------------------------
def fig_robustness(agg: Sequence[dict], x: str = "model.tau_v", y: str = "model.tau_m",
                   eps: str = "eps_peak", min_p_tau: float = 0.25,
                   title: str | None = None) -> Figure:
    """Paper Fig. 5: P(central T1) over (τ_v, τ_m), τ_c and peak ε_xx − ε_yy against τ_v.

    Panels: **A** P(central T1) heat map on log axes (cell text: central/ok runs; P(any T1)
    in brackets when it is below 1, which the paper never saw); **B** τ_c against τ_v, one
    line per τ_m, where P(central) ≥ ``min_p_tau``, with the paper's τ_c ∝ τ_v^½ for
    reference; **C** the peak (most negative) ε_xx − ε_yy against τ_v, one line per τ_m.
    Error bars: 95 % bootstrap intervals of the mean (the paper shades the standard error).

    Parameters
    ----------
    agg : sequence of dict
        :func:`~t1taichi.sweep.aggregate.aggregate` rows over ``x`` and ``y``.
    x, y : str
        Grid columns (horizontal axis and line family).
    eps : str
        ``"eps_peak"`` (default) or ``"eps"`` (the aggregate's ε column).
    min_p_tau : float
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    def cell_text(r):
        n = int(cell_float(r.get("n_ok")) or 0)
        if not n:
            return ""
        s = f"{int(cell_float(r['n_central']))}/{n}"
        if cell_float(r["p_any_t1"]) < 1:
            s += f"\n(any {int(cell_float(r['n_any_t1']))})"
        return s

    with matplotlib.rc_context(BASE_STYLE):
        fig = _figure(10.5, 3.1)
        axes = fig.subplots(1, 3)
        _heatmap(axes[0], agg, x, y, "p_central", cmap="Blues", vmin=0, vmax=1, log=True,
                 text=cell_text, label="P(central T1)")
        axes[0].set_xlabel(_label(x))
        axes[0].set_ylabel(_label(y))
        axes[0].set_title("A  P(central T1)")
        fams = sorted({r[y] for r in agg})
        cols = _colors(len(fams))
        _lines(axes[1], agg, x, y, "tau_c", colors=cols, log=True,
               label_fmt=lambda v: rf"$\tau_m$ = {v:g}", count="tau_c_n",
               keep=lambda r: cell_float(r["p_central"]) >= min_p_tau)
        axes[1].set_yscale("log")
        _plain_log_ticks(axes[1].yaxis)
        pts = [(r[x], cell_float(r["tau_c_mean"])) for r in agg
               if cell_float(r["p_central"]) >= min_p_tau
               and math.isfinite(cell_float(r["tau_c_mean"]))]
        if pts:
            xv = np.array(sorted({p[0] for p in pts}))
            ref = np.exp(np.mean([math.log(v) - 0.5 * math.log(u) for u, v in pts]))
            axes[1].plot(xv, ref * np.sqrt(xv), color="0.5", ls="--", lw=0.9,
                         label=r"$\propto\tau_v^{1/2}$")
        axes[1].set_xlabel(_label(x))
        axes[1].set_ylabel(r"$\tau_c$ ($t^*$)")
        axes[1].set_title(rf"B  $\tau_c$ (P(central) $\geq$ {min_p_tau:g})")
        _legend(axes[1])
        _lines(axes[2], agg, x, y, eps, colors=cols, log=True,
               label_fmt=lambda v: rf"$\tau_m$ = {v:g}")
        axes[2].axhline(0.0, color="0.6", lw=0.6)
        axes[2].set_xlabel(_label(x))
        axes[2].set_ylabel(r"peak $\varepsilon^{tot}_{xx}-\varepsilon^{tot}_{yy}$"
                           if eps == "eps_peak" else
                           r"$\varepsilon^{tot}_{xx}-\varepsilon^{tot}_{yy}$")
        axes[2].set_title("C  convergence–extension (95 % CI)")
        _legend(axes[2])
        if title:
            _suptitle(fig, title)
    return fig


# --- Figs. 6-7: the random patch ----------------------------------------------------------------
def draw_tissue(ax, frame: dict, color: str = "myosin", linewidth: float = 1.2):
    """Draw one frame: cells filled grey by type, junctions coloured by myosin or tension.

    Junction myosin is the mean over the sides that face a cell (the outside has none), on
    the renderer's fixed scale (:data:`t1taichi.render.colors.MYOSIN`, 0 … 2); tension on
    :data:`t1taichi.render.colors.TENSION` (−0.2 … 0.8 f*).

    Parameters
    ----------
    ax : matplotlib Axes
    frame : dict
        A frame (docs/FORMAT.md): ``x``, ``cell_offsets``, ``cell_vertices``, ``cell_type``,
        ``edge_vertices``, ``edge_cells``, ``myosin``, ``tension``.
    color : {"myosin", "tension"}
    linewidth : float

    Returns
    -------
    matplotlib.collections.LineCollection
        The junctions (its ``cmap``/``norm`` make the colour bar).
    """
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.colors import Normalize, TwoSlopeNorm

    from t1taichi.render import colors

    if color not in ("myosin", "tension"):
        raise ValueError(f"color must be 'myosin' or 'tension', not {color!r}")
    x = np.asarray(frame["x"], dtype=np.float64)
    off = np.asarray(frame["cell_offsets"])
    cv = np.asarray(frame["cell_vertices"])
    polys = [x[cv[off[c]:off[c + 1]]] for c in range(len(off) - 1)]
    fills = colors.type_rgb(frame["cell_type"])
    ax.add_collection(PolyCollection(polys, facecolors=fills, edgecolors="none"))
    ev = np.asarray(frame["edge_vertices"])
    if color == "myosin":
        my = np.asarray(frame["myosin"], dtype=np.float64)
        inside = np.asarray(frame["edge_cells"]) >= 0
        values = np.where(inside, my, 0.0).sum(1) / np.maximum(inside.sum(1), 1)
    else:
        values = np.asarray(frame["tension"], dtype=np.float64)
    scale = colors.SCALES[color]
    norm = (TwoSlopeNorm(scale.vcenter, scale.vmin, scale.vmax) if scale.vcenter is not None
            else Normalize(scale.vmin, scale.vmax))
    lines = LineCollection(x[ev], array=values, cmap=scale.cmap, norm=norm,
                           linewidths=linewidth, capstyle="round")
    ax.add_collection(lines)
    ax.set_xlim(x[:, 0].min() - 0.5, x[:, 0].max() + 0.5)
    ax.set_ylim(x[:, 1].min() - 0.5, x[:, 1].max() + 0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return lines


def fig_random(agg: Sequence[dict], snapshots: dict | None = None,
               x: str = "model.f_pull", y: str = "model.beta", color: str = "myosin",
               pol_beta: float = 0.5, title: str | None = None) -> Figure:
    """Paper Figs. 6–7: snapshots of the random patch over (f_pull, β), and ε against f_pull.

    Left, a grid of snapshots (columns f_pull, rows β with the largest on top, as a phase
    diagram; Fig. 6), each titled with the mean number of flicker-filtered forward T1s after
    activation over the point's finished runs.  Right, from top: ε_xx − ε_yy of the active
    cells at the end of the run against f_pull, one line per β, with 95 % bootstrap
    intervals over patches (Fig. 7C); the normalised xx (solid) and yy (dashed) components
    of the myosin, tension and shape tensors at the end against f_pull at β = ``pol_beta``
    (Fig. 7D; drawn when ``agg`` has the
    :data:`~t1taichi.sweep.aggregate.POLARISATION_COLUMNS`); the net (filtered) and raw
    forward T1s after activation.

    Parameters
    ----------
    agg : sequence of dict
        :func:`~t1taichi.sweep.aggregate.aggregate` rows over ``x`` and ``y`` (with
        ``eps_key`` the end-of-run ε).
    snapshots : dict, optional
        ``{(x value, y value): frame}``; a frame may carry a ``"label"`` string (e.g. that the
        run stopped early).  Missing points are left blank.
    x, y : str
    color : {"myosin", "tension"}
        Junction colouring of the snapshots.
    pol_beta : float
        The β of the polarisation panel (the grid's β nearest to it).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    from t1taichi.render import colors

    xs = sorted({r[x] for r in agg})
    ys = sorted({r[y] for r in agg})
    by = {(r[x], r[y]): r for r in agg}
    snapshots = snapshots or {}
    nx, ny = len(xs), len(ys)
    with matplotlib.rc_context(BASE_STYLE):
        fig = _figure(2.0 * nx + 3.6, max(2.0 * ny, 4.4) + 0.4)
        outer = fig.add_gridspec(1, 2, width_ratios=[2.0 * nx, 3.4])
        left = outer[0].subgridspec(ny, nx, wspace=0.04, hspace=0.12)
        has_pol = bool(agg) and "pol_myosin_xx_mean" in agg[0]
        right = outer[1].subgridspec(3 if has_pol else 2, 1, hspace=0.1)
        mappable = None
        for j, yv in enumerate(reversed(ys)):
            for i, xv in enumerate(xs):
                ax = fig.add_subplot(left[j, i])
                frame = snapshots.get((xv, yv))
                if frame is not None:
                    mappable = draw_tissue(ax, frame, color=color, linewidth=0.8)
                else:
                    ax.set_xticks([])
                    ax.set_yticks([])
                r = by.get((xv, yv))
                net = cell_float(r["n_t1_net_mean"]) if r else math.nan
                if math.isfinite(net):
                    head = f"net T1s {net:.1f}"
                elif r and cell_float(r["n_failed"]) > 0:
                    head = "all runs stopped"
                else:
                    head = "no run"
                if frame is not None and frame.get("label"):
                    head += f"\n{frame['label']}"
                ax.set_title(head, fontsize=6.5, pad=2)
                if j == ny - 1:
                    ax.set_xlabel(f"{_label(x)} = {xv:g}", fontsize=7)
                if i == 0:
                    ax.set_ylabel(f"{_label(y)} = {yv:g}", fontsize=7)
        if mappable is not None:
            bar = fig.colorbar(mappable, ax=fig.axes[:], location="bottom", shrink=0.35,
                               pad=0.01, aspect=30)
            bar.set_label(colors.SCALES[color].label)
        ax = fig.add_subplot(right[0])
        cols = _colors(ny)
        _lines(ax, agg, x, y, "eps", colors=cols, label_fmt=lambda b: rf"$\beta$ = {b:g}",
               count="eps_n")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(r"$\varepsilon^{tot}_{xx}-\varepsilon^{tot}_{yy}$ (end)")
        ax.set_title("CE (mean, 95 % CI)", fontsize=8)
        _legend(ax)
        if has_pol:
            bp = min(ys, key=lambda v: abs(v - pol_beta))
            pts = sorted((r for r in agg if r[y] == bp), key=lambda r: r[x])
            axp = fig.add_subplot(right[1], sharex=ax)
            for name, c in (("myosin", "tab:green"), ("tension", "tab:red"),
                            ("shape", "k")):
                for comp, ls in (("xx", "-"), ("yy", "--")):
                    col = f"pol_{name}_{comp}"
                    m = np.array([cell_float(r[f"{col}_mean"]) for r in pts])
                    lo = np.array([cell_float(r[f"{col}_lo"]) for r in pts])
                    hi = np.array([cell_float(r[f"{col}_hi"]) for r in pts])
                    axp.errorbar([r[x] for r in pts], m, yerr=[np.clip(m - lo, 0, None),
                                                                np.clip(hi - m, 0, None)],
                                 color=c, ls=ls, marker="o", ms=2.5, capsize=2, lw=1.0,
                                 label=f"{name} {comp}")
            axp.set_ylabel("polarisation (end)")
            axp.set_title(rf"$\beta$ = {bp:g}: xx solid, yy dashed", fontsize=8)
            axp.legend(loc="best", fontsize=5.5, ncol=3)
        ax2 = fig.add_subplot(right[2 if has_pol else 1], sharex=ax)
        for k, yv in enumerate(ys):
            pts = sorted((r for r in agg if r[y] == yv), key=lambda r: r[x])
            xv = [r[x] for r in pts]
            ax2.plot(xv, [cell_float(r["n_t1_net_mean"]) for r in pts], "o-", color=cols[k],
                     ms=3, label=rf"$\beta$ = {yv:g} net")
            ax2.plot(xv, [cell_float(r["n_t1_raw_mean"]) for r in pts], "s:", color=cols[k],
                     ms=2.5, lw=0.9)
        raw = [cell_float(r["n_t1_raw_mean"]) for r in agg]
        if max((v for v in raw if math.isfinite(v)), default=0.0) > 100:
            ax2.set_yscale("symlog", linthresh=10)
        ax2.set_xlabel(_label(x))
        ax2.set_ylabel("forward T1s after activation")
        ax2.set_title("per run: net solid, raw dotted", fontsize=8)
        if title:
            _suptitle(fig, title)
    return fig
