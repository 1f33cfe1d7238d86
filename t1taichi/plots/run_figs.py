"""The one-page summary figure of a run (`t1taichi run --summary out.png`)."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from t1taichi.events import FORWARD

__all__ = ["summary_figure"]


#: Font sizes of the summary figure (readable at full-page width).
_RC = {"font.size": 10.5, "axes.titlesize": 11, "axes.labelsize": 10.5, "legend.fontsize": 9.5,
       "legend.framealpha": 0.9}


def _traces(traj, pair):
    """Per frame: tissue means, and the junction between two cells (NaN where they do not
    share one).

    Returns
    -------
    dict of (n_frames,) float64
        ``m_mean`` and ``T_mean`` (mean junction myosin over the sides facing a cell, and
        mean tension, over all junctions); with a pair, ``l``, ``l0``, ``T``, ``m1``, ``m2``
        (length and rest length in a, tension in f*, the myosin on each cell's side).
    """
    from t1taichi.render.drawing import junction_myosin_mean

    n = len(traj)
    out = {k: np.full(n, np.nan) for k in ("m_mean", "T_mean", "l", "l0", "T", "m1", "m2")}
    for i in range(n):
        f = traj[i]
        out["m_mean"][i] = junction_myosin_mean(f).mean()
        out["T_mean"][i] = np.mean(f["tension"])
        if pair is None:
            continue
        ec = f["edge_cells"]
        hit = np.flatnonzero(((ec[:, 0] == pair[0]) & (ec[:, 1] == pair[1]))
                             | ((ec[:, 0] == pair[1]) & (ec[:, 1] == pair[0])))
        if len(hit):
            e = hit[0]
            a, b = f["edge_vertices"][e]
            out["l"][i] = np.linalg.norm(f["x"][b] - f["x"][a])
            out["l0"][i] = f["l0"][e]
            out["T"][i] = f["tension"][e]
            s = 0 if ec[e, 0] == pair[0] else 1
            out["m1"][i] = f["myosin"][e, s]
            out["m2"][i] = f["myosin"][e, 1 - s]
    return out


def _mark(ax, t_pull, t1):
    """Activation (solid) and the first T1 (dashed) on a time axis."""
    if t_pull is not None:
        ax.axvline(t_pull, color="0.35", lw=1.0, label="activation")
    if t1 is not None:
        ax.axvline(t1, color="0.35", lw=1.0, ls="--", label="first T1")


def summary_figure(traj, path, central=None, t_pull=None):
    """Write a summary PNG of a run: six panels, all used.

    Top: the first and last frame, as in the movie (colour bar, time, legend).  Bottom: the
    cumulative T1 count; for a hexagonal inclusion (``central`` given) the central junction's
    length and rest length, and its tension and myosin on both sides; tissue means of
    myosin and tension.

    Parameters
    ----------
    traj : Trajectory
        An open trajectory (``t1taichi.io.open_trajectory``).
    path : str or Path
    central : (int, int) or None
        The cell pair of the central junction (hexagonal inclusion).
    t_pull : float or None
        Activation time (t*), marked on the time axes.

    Returns
    -------
    path
    """
    import matplotlib

    from t1taichi.render.drawing import union_bounds
    from t1taichi.render.movie import FrameRenderer

    times = np.asarray(traj.times)
    ev = traj.events
    fwd = np.sort(ev["t"][ev["kind"] == FORWARD])
    t1 = fwd[0] if len(fwd) else None
    tr = _traces(traj, central)
    with matplotlib.rc_context(_RC):
        fig = Figure(figsize=(16, 10), dpi=110, layout="constrained")
        FigureCanvasAgg(fig)
        grid = fig.add_gridspec(2, 1, height_ratios=(1.35, 1.0))
        top = grid[0].subgridspec(1, 2)
        bottom = grid[1].subgridspec(1, 4 if central is not None else 2)
        first, last = traj[0], traj[len(traj) - 1]
        bounds = union_bounds([first, last])
        with FrameRenderer(size=(1024, 680), color="myosin", fill="type", bounds=bounds,
                           backend="raster") as r:
            for k, (frame, title) in enumerate(((first, "start"), (last, "end"))):
                ax = fig.add_subplot(top[0, k])
                ax.imshow(r.render(frame))
                ax.set_title(f"{title}: t = {frame['t']:.0f} t*")
                ax.axis("off")
        ax = fig.add_subplot(bottom[0, 0])
        ax.step(np.concatenate([[0], fwd, [times[-1]]]),
                np.concatenate([[0], np.arange(1, len(fwd) + 1), [len(fwd)]]), where="post",
                color="k", label="forward T1s")
        _mark(ax, t_pull, None)
        ax.set_xlabel("t (t*)")
        ax.set_ylabel("forward T1s (cumulative)")
        ax.set_title(f"{len(fwd)} forward T1s ({len(ev)} topology events)")
        ax.legend(loc="upper left")
        if central is not None:
            ax = fig.add_subplot(bottom[0, 1])
            ax.plot(times, tr["l"], "k", label="length l")
            ax.plot(times, tr["l0"], "C0", label="rest length l0")
            ax.set_ylabel("a")
            ax.set_title("central junction (gone after its T1)")
            _mark(ax, t_pull, t1)
            ax.legend(loc="best")
            ax = fig.add_subplot(bottom[0, 2])
            ax.plot(times, tr["T"], "C3", label="tension T (f*)")
            ax.plot(times, tr["m1"], "C2", label="myosin, one side")
            ax.plot(times, tr["m2"], "C2", ls=":", label="myosin, other side")
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.set_title("central junction: T and myosin")
            _mark(ax, t_pull, t1)
            ax.legend(loc="best")
            ax_mean = fig.add_subplot(bottom[0, 3])
        else:
            ax_mean = fig.add_subplot(bottom[0, 1])
        ax_mean.plot(times, tr["m_mean"], "C4", label="mean junction myosin")
        ax_mean.plot(times, tr["T_mean"], "C3", label="mean tension T (f*)")
        ax_mean.set_title("tissue means over all junctions")
        _mark(ax_mean, t_pull, t1)
        ax_mean.legend(loc="best")
        for a in fig.axes[2:]:
            a.set_xlabel("t (t*)")
        fig.savefig(path)
    return path
