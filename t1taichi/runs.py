"""Running a scene's protocol into an HDF5 trajectory (``t1taichi run``, a sweep's points).

A run records the initial state and then every ``record.every`` steps
(:class:`t1taichi.io.Recorder`, with the scene's ``record.compression``).  It starts
afresh, rewriting the file, or continues an interrupted run of the same scene from the
file's last complete frame, bit for bit as if it had never stopped (docs/FORMAT.md).

Examples
--------
>>> from t1taichi.scenes import load_scene                                # doctest: +SKIP
>>> sim = run_to_file(load_scene("hex"), "out/hex.h5")                   # doctest: +SKIP
>>> sim = run_to_file(load_scene("hex"), "out/hex.h5", resume=True)      # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

from t1taichi.errors import InputError

__all__ = ["NotResumable", "run_to_file", "start_run"]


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
        rec = Recorder(path, every=scene.record.every, mode="a" if resume else "w",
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
