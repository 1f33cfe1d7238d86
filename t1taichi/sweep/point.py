"""One point of a sweep: its task, the worker function that runs it, and its row.

:func:`make_tasks` turns a sweep into one picklable task dict per point; :func:`execute_task`
runs a task in whatever process it is sent to (a local worker of :mod:`t1taichi.sweep.runner`,
a Dask worker of :mod:`t1taichi.sweep.dask`, or this process) and returns the point's row.
A point that raises (an invalid parameter value, a stopped run, any other error) gives a row
with ``status = "failed"`` and a one-line ``error``; :func:`failed_row` is the row of a point
whose worker gave none.  The analysis step runs after the simulation, on the point's
trajectory or on the frames kept in memory (:class:`FrameCollector`).
"""

from __future__ import annotations

import importlib
import os
import socket
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

from t1taichi.errors import InputError
from t1taichi.sweep.spec import SweepSpec
from t1taichi.sweep.table import LAST_COLUMNS

__all__ = ["make_tasks", "group_tasks", "execute_task", "default_analysis", "AnalysisUnavailable",
           "FrameCollector", "one_line", "base_row", "failed_row", "flatten"]

#: Run-summary keys (t1taichi.runs.run_summary) not copied into a row: the row has its own
#: seed, scene, wall time and trajectory columns.
_SUMMARY_SKIP = ("scene", "seed", "outputs", "wall_time_s")
_ERROR_CHARS = 500


class AnalysisUnavailable(RuntimeError):
    """The analysis step cannot run here (e.g. :mod:`t1taichi.analysis` is not importable);
    the point is still "ok" and its ``note`` says why the analysis columns are empty."""


# --- the analysis step ---------------------------------------------------------------------
def default_analysis(source, events, scene) -> dict:
    """The sweep's default analysis: :func:`t1taichi.analysis.summary.analyze`.

    Parameters
    ----------
    source : Trajectory or list of dict
        The point's trajectory (with ``[output] trajectories = true``) or its frames, recorded
        every ``record.every`` steps from the initial state.
    events : (n,) EVENT_DTYPE
        The run's event log.
    scene : Scene
        The point's scene (its protocol gives the activation time t_pull).

    Returns
    -------
    dict
        The analysis summary (nested dicts are flattened into ``analysis.a.b`` columns).

    Raises
    ------
    AnalysisUnavailable
        When :mod:`t1taichi.analysis` cannot be imported.
    """
    try:
        from t1taichi.analysis.summary import analyze
    except ImportError as err:
        raise AnalysisUnavailable(f"t1taichi.analysis is not available ({err})") from None
    return analyze(source, events=events, t_pull=scene.protocol.t_pull)


def _analysis_ref(analysis) -> str | None:
    """``True``/``False``/``"module:function"``/a module-level function -> a reference that a
    worker process can import (or None for no analysis)."""
    if analysis is False or analysis is None:
        return None
    if analysis is True:
        return f"{__name__}:default_analysis"
    if isinstance(analysis, str):
        return analysis
    if callable(analysis):
        ref = f"{analysis.__module__}:{analysis.__qualname__}"
        try:
            ok = _resolve(ref) is analysis and analysis.__module__ != "__main__"
        except (ImportError, AttributeError):
            ok = False
        if not ok:
            raise ValueError(f"analysis function {analysis!r} must be a module-level function "
                             "of an importable module (worker processes import it by name)")
        return ref
    raise ValueError(f"analysis = {analysis!r}: expected True, False, 'module:function' or a "
                     "function")


def _resolve(ref: str) -> Callable:
    mod, _, name = ref.partition(":")
    obj = importlib.import_module(mod)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


# --- one point ----------------------------------------------------------------------------------
def make_tasks(spec: SweepSpec, out_dir: str | Path, analysis=None, resume: bool = True
               ) -> list[dict]:
    """One task dict per point of ``spec``: everything a worker needs, picklable.

    Parameters
    ----------
    spec : SweepSpec
    out_dir : path
        The sweep's output directory (trajectories go to ``out_dir/trajectories``).
    analysis : bool, str or function, optional
        Overrides ``spec.output.analysis``.
    resume : bool
        Whether a point may continue its own half-written trajectory.
    """
    out_dir = Path(out_dir).resolve()
    ref = _analysis_ref(spec.output.analysis if analysis is None else analysis)
    tasks = []
    for p in spec.points():
        tasks.append({
            "id": p.id, "index": p.index, "scene": spec.scene, "overrides": p.overrides,
            "params": p.params, "seed": p.seed, "analysis": ref, "resume": bool(resume),
            "trajectory": (f"trajectories/{p.id}.h5" if spec.output.trajectories else None),
            "out_dir": str(out_dir),
        })
    return tasks


class FrameCollector:
    """Observer keeping snapshots in memory (the initial state, then every ``every`` steps),
    for the analysis of points that write no trajectory."""

    frames_only = True   # reads only snapshots (t1taichi.observers)

    def __init__(self, every: int):
        self.every = int(every)
        self.frames: list[dict] = []

    def start(self, sim) -> None:
        """Keep the initial state."""
        self.frames.append(sim.snapshot())

    def __call__(self, sim) -> None:
        self.frames.append(sim.snapshot())

    def close(self) -> None:
        """Nothing to release."""

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, i):
        return self.frames[i]


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


def one_line(err: BaseException) -> str:
    """``"TypeName: message"`` on one line, at most 500 characters."""
    text = " ".join(str(err).split()) or repr(err)
    text = f"{type(err).__name__}: {text}"
    return text if len(text) <= _ERROR_CHARS else text[: _ERROR_CHARS - 3] + "..."


def base_row(task: dict) -> dict:
    """The identifying part of a point's row: id, index, grid values, seed."""
    row = {"point_id": task["id"], "index": task["index"], "status": "failed"}
    row.update(task["params"])
    row["seed"] = task["seed"]
    row.update(dict.fromkeys(LAST_COLUMNS))
    return row


def failed_row(task: dict, error: str, worker: str | None = None) -> dict | list[dict]:
    """The row of a point that produced no result of its own (e.g. its worker died); the rows
    of every point of a group task (:func:`group_tasks`)."""
    if "group" in task:
        return [failed_row(t, error, worker) for t in task["group"]]
    row = base_row(task)
    row.update(error=error, worker=worker, finished_at=_now())
    return row


def group_tasks(tasks: list[dict], pack: int) -> list[dict]:
    """The tasks with the seeds of each grid point packed, up to ``pack`` per group.

    A group task ``{"id": …, "group": [task, …]}`` runs its points as one packed simulation
    (:func:`execute_task` returns their rows); a point alone stays a plain task.  Tasks keep
    their order.
    """
    if pack <= 1:
        return list(tasks)
    groups: dict[str, list[dict]] = {}
    for t in tasks:
        key = repr((t["scene"], sorted((k, repr(v)) for k, v in t["overrides"].items()
                                       if k != "run.seed"), t["analysis"], t["trajectory"]))
        groups.setdefault(key, []).append(t)
    out = []
    for members in groups.values():
        for i in range(0, len(members), pack):
            chunk = members[i: i + pack]
            out.append(chunk[0] if len(chunk) == 1 else {"id": chunk[0]["id"], "group": chunk})
    return out


def flatten(d: dict, prefix: str = "") -> dict:
    """Nested dicts -> one level with dotted keys; lists and scalars kept as they are."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _ensure_runtime(options, threads: int | None) -> None:
    """Initialise this process's Taichi at its first point (later points reuse it)."""
    from t1taichi.engine import runtime

    if runtime.current() is None:
        runtime.init(options.arch, options.precision,
                     options.threads if options.threads is not None else threads)


def _simulate(scene, task: dict, holder: dict):
    """Run the point's protocol; returns the analysis source (frames, a path, or None).

    The simulation is put into ``holder["sim"]`` as soon as it exists, so that a run stopped
    by an error still reports how far it got.  With a trajectory: continue a half-written one
    of this point when ``task["resume"]`` (bit for bit as if never stopped), else write it
    afresh.
    """
    from t1taichi.runs import start_run

    if task["trajectory"] is None:
        collector = FrameCollector(scene.record_ticks) if task["analysis"] else None
        sim = holder["sim"] = scene.simulation(
            observers=[collector] if collector is not None else [])
        sim.run_protocol()
        return collector
    path = Path(task["out_dir"]) / task["trajectory"]
    sim = None
    if task["resume"] and path.exists():
        try:
            sim, rec = start_run(scene, path, resume=True)
        except (InputError, OSError, ValueError):  # not resumable: start this point afresh
            sim = None
    if sim is None:
        sim, rec = start_run(scene, path)
    holder["sim"] = sim
    with rec:
        sim.run_protocol()
    return path


def execute_task(task: dict, worker: str | None = None, threads: int | None = None
                 ) -> dict | list[dict]:
    """Run one point and return its row (a group task: its points' rows, in order); never
    raises for a failing point.

    Parameters
    ----------
    task : dict
        From :func:`make_tasks`.
    worker : str, optional
        Name written into the row (default ``host:pid``).
    threads : int, optional
        CPU threads for Taichi if this process has not initialised it yet and the scene does
        not set ``run.threads``.

    Returns
    -------
    dict
        The row: ``point_id``, ``index``, ``status`` ("ok" or "failed"), the grid values,
        ``seed``, ``scene``, the run summary (``steps``, ``t``, ``n_t1``, ``n_collapse``,
        ``n_backward``, ``first_t1_time``, ``first_t1_time_raw``, ``first_t1_central``, ...;
        :func:`t1taichi.runs.run_summary`), ``analysis.*``,
        ``trajectory``, ``note``, ``error``, ``wall_time_s`` (the whole point: scene, run,
        analysis), ``run_wall_time_s`` (stepping only), ``worker``, ``started_at``,
        ``finished_at`` (UTC, ISO 8601).
    """
    from t1taichi.runs import run_summary
    from t1taichi.scenes import load_scene

    if "group" in task:
        return _execute_group(task["group"], worker, threads)
    row = base_row(task)
    row["worker"] = _worker(worker)
    row["started_at"] = _now()
    t0 = time.perf_counter()
    scene = source = None
    holder: dict = {}
    try:
        scene = load_scene(task["scene"], overrides=task["overrides"])
        row["scene"] = scene.name
        if task["seed"] is None:
            row["seed"] = scene.options.seed
        _ensure_runtime(scene.options, threads)
        source = _simulate(scene, task, holder)
        row["status"] = "ok"
    except Exception as err:  # a failing point must not stop the sweep
        row["error"] = one_line(err)
    sim = holder.get("sim")
    if sim is not None:
        row.update(_summary_columns(run_summary(sim, scene, wall_time=sim.wall_time)))
    if row["status"] == "ok":
        row["trajectory"] = task["trajectory"]
        if task["analysis"]:
            row.update(_run_analysis(task, source, sim.events.array, scene))
    if sim is not None:
        sim.close()  # the next point in this process reuses its device state and kernels
    row["wall_time_s"] = time.perf_counter() - t0
    row["finished_at"] = _now()
    return row


def _execute_group(tasks: list[dict], worker, threads) -> list[dict]:
    """The points of one grid point with different seeds as one packed simulation
    (:func:`t1taichi.sweep.ensemble.pack_scene`); each row as the point alone would give it.

    A packed run stops for all its copies when one copy's guard fires, so then every point
    runs again alone, and each gets the row it gets alone.
    """
    from t1taichi.scenes import load_scene
    from t1taichi.sweep.ensemble import copy_summaries, pack_scene

    worker = _worker(worker)
    started, t0 = _now(), time.perf_counter()
    analysis = tasks[0]["analysis"]
    sim = None
    try:
        scene = load_scene(tasks[0]["scene"], overrides=tasks[0]["overrides"])
        _ensure_runtime(scene.options, threads)
        ens = pack_scene(scene, [t["seed"] for t in tasks])
        collector = FrameCollector(scene.record_ticks) if analysis else None
        sim = ens.simulation(scene, observers=[collector] if collector is not None else [])
        sim.run_protocol()
    except Exception:  # noqa: BLE001 - the points run alone and report their own errors
        if sim is not None:
            sim.close()
        return [execute_task(t, worker, threads) for t in tasks]
    rows, events = [], sim.events.array
    for i, (task, summary) in enumerate(zip(tasks, copy_summaries(sim, ens, scene),
                                            strict=True)):
        row = base_row(task)
        row.update(status="ok", scene=scene.name, worker=worker, started_at=started,
                   trajectory=None)
        row.update(_summary_columns(summary, len(tasks)))
        if analysis:
            frames = [ens.unpack_frame(f, i) for f in collector.frames]
            row.update(_run_analysis(task, frames, ens.split_events(events, i), scene))
        rows.append(row)
    sim.close()
    wall, finished = (time.perf_counter() - t0) / len(tasks), _now()
    for row in rows:
        row.update(wall_time_s=wall, finished_at=finished)
    return rows


def _worker(name: str | None) -> str:
    """The row's ``worker``: the name given, else ``host:pid``."""
    return name or f"{socket.gethostname()}:{os.getpid()}"


def _summary_columns(summary: dict, share: int = 1) -> dict:
    """A run summary's columns of a row; ``run_wall_time_s`` is the stepping time divided by
    the points that shared the run (a packed group)."""
    cols = {k: v for k, v in summary.items() if k not in _SUMMARY_SKIP}
    cols["run_wall_time_s"] = summary["wall_time_s"] / share
    return cols


def _run_analysis(task: dict, source, events, scene) -> dict:
    """``task``'s analysis of its trajectory file, or of its frames (a list, or a
    :class:`FrameCollector`) with the event log ``events``."""
    try:
        fn = _resolve(task["analysis"])
        if isinstance(source, Path):
            from t1taichi.io import open_trajectory

            with open_trajectory(source) as traj:
                result = fn(traj, traj.events, scene)
        else:
            frames = source.frames if isinstance(source, FrameCollector) else source
            result = fn(frames, events, scene)
    except AnalysisUnavailable as err:
        return {"note": f"analysis skipped: {err}"}
    except Exception as err:  # the run itself succeeded: keep its numbers
        return {"note": f"analysis failed: {one_line(err)}"}
    if not isinstance(result, dict):
        return {"note": f"analysis failed: {task['analysis']} returned "
                        f"{type(result).__name__}, not a dict"}
    return flatten(result, "analysis.")
