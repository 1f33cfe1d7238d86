"""The one-page summary figure of a run (`t1taichi run --summary out.png`)."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from t1taichi.events import FORWARD

__all__ = ["summary_figure"]


def _pair_trace(traj, pair):
    """Length, rest length, tension, myosin (both sides) of the junction between two cells,
    per frame (NaN where the cells are not neighbours)."""
    n = len(traj)
    out = {k: np.full(n, np.nan) for k in ("l", "l0", "T", "m1", "m2")}
    for i in range(n):
        f = traj[i]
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


def summary_figure(traj, path, central=None, t_pull=None):
    """Write a summary PNG: first and last frame, the central junction's traces (hexagonal
    scenes) and the cumulative T1 count.

    Parameters
    ----------
    traj : Trajectory
        An open trajectory (``t1taichi.io.open_trajectory``).
    path : str or Path
    central : (int, int) or None
        The cell pair of the central junction (hexagonal inclusion).
    t_pull : float or None
        Activation time (t*), marked on the time axes.
    """
    from t1taichi.render.movie import FrameRenderer

    fig = Figure(figsize=(12, 8), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 3)
    first, last = traj[0], traj[len(traj) - 1]
    with FrameRenderer(size=(512, 512), color="myosin", fill="type", backend="mpl") as r:
        for k, (frame, title) in enumerate(((first, "start"), (last, "end"))):
            ax = fig.add_subplot(grid[0, k])
            ax.imshow(r.render(frame))
            ax.set_title(f"{title}: t = {frame['t']:.0f} t*")
            ax.axis("off")
    times = np.asarray(traj.times)
    ev = traj.events
    ax = fig.add_subplot(grid[0, 2])
    fwd = np.sort(ev["t"][ev["kind"] == FORWARD])
    ax.step(np.concatenate([[0], fwd, [times[-1]]]),
            np.concatenate([[0], np.arange(1, len(fwd) + 1), [len(fwd)]]), where="post")
    ax.set_xlabel("t (t*)")
    ax.set_ylabel("forward T1s (cumulative)")
    ax.set_title(f"{len(fwd)} T1s, {len(ev)} topology events")
    if central is not None:
        tr = _pair_trace(traj, central)
        ax1 = fig.add_subplot(grid[1, :2])
        ax1.plot(times, tr["l"], "k", label="length l")
        ax1.plot(times, tr["l0"], "b", label="rest length l0")
        ax1.plot(times, tr["T"], "r", label="tension T")
        ax1.plot(times, tr["m1"], "g", label="myosin (both sides)")
        ax1.plot(times, tr["m2"], "g", alpha=0.6)
        for t in fwd[:1]:
            ax1.axvline(t, color="grey", ls="--", lw=1)
        ax1.set_xlabel("t (t*)")
        ax1.set_title("central junction (absent after its T1)")
        ax1.legend(loc="upper left", fontsize=8)
    for ax in fig.axes[2:]:
        if t_pull is not None:
            ax.axvline(t_pull, color="k", lw=0.8, alpha=0.5)
    fig.savefig(path)
    return path
