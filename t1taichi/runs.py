"""Running a scene's protocol into an HDF5 trajectory (``t1taichi run``, a sweep's points),
and the run's summary.

A run records the initial state and then every ``record.every`` steps
(:class:`t1taichi.io.Recorder`, with the scene's ``record.compression``).  It starts
afresh, rewriting the file, or continues an interrupted run of the same scene from the
file's last complete frame, bit for bit as if it had never stopped (docs/FORMAT.md).

:func:`run_summary` gives the numbers ``t1taichi run --json`` prints and sweeps tabulate.
Its T1 numbers come from the event log through :func:`t1taichi.analysis.summary.t1_summary`,
so that a name means the same here as in ``t1taichi analyze``: ``first_t1_time`` is the
first forward T1 that the flicker filter keeps (window
:data:`t1taichi.analysis.t1stats.DEFAULT_FLICKER_WINDOW`), ``first_t1_time_raw`` the first
before the filter.

Examples
--------
>>> from t1taichi.scenes import load_scene                                # doctest: +SKIP
>>> sim = run_to_file(load_scene("hex"), "out/hex.h5")                   # doctest: +SKIP
>>> sim = run_to_file(load_scene("hex"), "out/hex.h5", resume=True)      # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

from t1taichi.errors import InputError

__all__ = ["NotResumable", "run_summary", "run_to_file", "start_run"]


class NotResumable(InputError):
    """The file to continue holds no run: it does not exist or has no complete frame."""


def start_run(scene, path, resume: bool = False):
    """The scene's simulation with a recorder on ``path`` attached, ready to run.

    Parameters
    ----------
    scene : Scene
        From :func:`t1taichi.scenes.load_scene`.
    path : path
        The trajectory; its folder is made if missing.
    resume : bool
        Continue the run in ``path`` from its last complete frame (state, step, phase and
        event log; the recorder appends); False writes ``path`` afresh.

    Returns
    -------
    (Simulation, Recorder)
        Run the simulation inside ``with recorder:``, which closes the file
        (:func:`run_to_file`).

    Raises
    ------
    NotResumable
        With ``resume``, when ``path`` does not exist or has no complete frame.
    InputError
        With ``resume``, when its last frame is not of this scene and protocol.
    OSError, ValueError
        When ``path`` cannot be read or written (e.g. another layout, docs/FORMAT.md).
    """
    from t1taichi.io import Recorder, open_trajectory

    path = Path(path)
    if resume and not path.exists():
        raise NotResumable(f"{path}: no such file")
    path.parent.mkdir(parents=True, exist_ok=True)
    compression = None if scene.record.compression == "none" else scene.record.compression
    sim = scene.simulation()
    try:
        if resume:
            with open_trajectory(path) as traj:
                if len(traj) == 0:
                    raise NotResumable(f"{path}: the file has no complete frame")
                sim.restore(traj.last_frame(), events=traj.events)
        rec = Recorder(path, every=scene.record_ticks, mode="a" if resume else "w",
                       compression=compression)
    except BaseException:
        sim.close()  # its device state back to the pool
        raise
    sim.add_observer(rec)
    return sim, rec


def run_to_file(scene, path, resume: bool = False, progress: bool = False):
    """Run a scene's protocol, recording its trajectory to ``path``.

    Parameters
    ----------
    scene, path, resume
        As for :func:`start_run`.
    progress : bool
        A progress bar per phase on stderr.

    Returns
    -------
    Simulation
        At the end of the protocol; the file is closed.

    Raises
    ------
    NotResumable, InputError, OSError, ValueError
        As :func:`start_run`; and what the run raises (e.g. a stability guard).
    """
    sim, rec = start_run(scene, path, resume)
    with rec:
        sim.run_protocol(progress=progress)
    return sim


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
    from t1taichi.analysis.summary import t1_summary
    from t1taichi.analysis.t1stats import filter_flicker

    t_pull = sim.protocol.t_pull
    pair = sim.central_pair(scene.tissue if scene is not None else None)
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
