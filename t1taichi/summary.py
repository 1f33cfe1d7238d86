"""Run summaries: the numbers ``t1taichi run --json`` prints and sweeps tabulate.

The T1 numbers come from the event log through :func:`t1taichi.analysis.summary.t1_summary`,
so that a name means the same here as in ``t1taichi analyze``: ``first_t1_time`` is the
first forward T1 that the flicker filter keeps (window
:data:`t1taichi.analysis.t1stats.DEFAULT_FLICKER_WINDOW`), ``first_t1_time_raw`` the first
before the filter.
"""

from __future__ import annotations

from t1taichi.analysis.summary import t1_summary
from t1taichi.analysis.t1stats import filter_flicker
from t1taichi.mesh import central_pair

__all__ = ["run_summary"]


def run_summary(sim, scene=None, wall_time=None, outputs=None) -> dict:
    """Summary of a finished run.

    Parameters
    ----------
    sim : Simulation
        After its run (its event log, step, time, seed and protocol are read).
    scene : Scene, optional
        Its name and tissue (for the central junction); by default the simulation's tissue.
    wall_time : float, optional
        Seconds to report; default ``sim.wall_time`` (time stepping).
    outputs : dict, optional
        Files written, reported as they are.

    Returns
    -------
    dict
        ``scene``, ``steps``, ``t`` (t*), ``wall_time_s``;
        ``n_t1``, ``n_collapse``, ``n_backward``: forward T1s, collapses and backward splits
        in the whole log (raw counts);
        ``first_t1_time``: time of the first flicker-filtered forward T1 at or after
        activation, from t_pull (t*), or None;
        ``first_t1_time_raw``: the same before the flicker filter;
        ``first_t1_central``: whether that first filtered T1 is the central junction of a
        hexagonal inclusion (None when there was no T1 or the scene has no central
        junction);
        ``seed``, ``outputs``.
    """
    t_pull = sim.protocol.t_pull
    pair = central_pair(scene.tissue if scene is not None else sim.tissue)
    t1 = t1_summary(filter_flicker(sim.events.array), t_pull, pair)
    return {
        "scene": scene.name if scene is not None else None,
        "steps": int(sim.step),
        "t": float(sim.t),
        "wall_time_s": float(wall_time if wall_time is not None else sim.wall_time),
        "n_t1": t1["n_t1"],
        "n_collapse": t1["n_collapse"],
        "n_backward": t1["n_backward"],
        "first_t1_time": t1["first_t1_time"],
        "first_t1_time_raw": t1["first_t1_time_raw"],
        "first_t1_central": t1["central_t1"] if t1["first_t1_time"] is not None else None,
        "seed": int(sim.options.seed),
        "outputs": dict(outputs or {}),
    }
