"""Running a sweep on a Dask distributed cluster (SPEC §8; optional extra ``dask``).

The same sweep, output directory and table as :func:`t1taichi.sweep.run_sweep`; only where
the points run differs.  This process connects a :class:`distributed.Client` to an existing
scheduler (``t1taichi sweep sweep.toml --scheduler tcp://host:8786``), or to a cluster object
(``distributed.LocalCluster``, ``dask_jobqueue.SLURMCluster``), submits one task per point to
run, and appends each row to ``points.jsonl`` as its task finishes, so resuming works as with
local workers.

Taichi is one runtime per process: run the workers as processes (``dask worker`` with its
nanny, ``LocalCluster(processes=True)``), ideally with one thread each.  The task function
initialises Taichi at its first point in a worker process and reuses it for every later point
there (module-level state of :mod:`t1taichi.engine.runtime`); a per-process lock makes points
that land on a multi-threaded worker run one after the other.
"""

from __future__ import annotations

import os
import socket
import threading
import uuid

from t1taichi.errors import InputError
from t1taichi.sweep.point import execute_task, failed_row, one_line
from t1taichi.sweep.runner import orchestrate, usable_cpus
from t1taichi.sweep.spec import SweepSpec

__all__ = ["run_sweep_dask", "run_point_task", "DaskBackend"]

#: Serialises the points of one worker process (Taichi kernels are not to be run from two
#: threads at once).
_PROCESS_LOCK = threading.Lock()


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):  # not inside a Dask worker
        return f"{socket.gethostname()}:{os.getpid()}"


def _host(address: str) -> str:
    """``"tcp://10.0.0.5:40123"`` -> ``"10.0.0.5"``."""
    return address.split("://", 1)[-1].rsplit(":", 1)[0]


def run_point_task(task: dict) -> dict:
    """The Dask task of one point: :func:`t1taichi.sweep.point.execute_task` in the worker.

    Parameters
    ----------
    task : dict
        From :func:`t1taichi.sweep.point.make_tasks`.

    Returns
    -------
    dict
        The point's row (``worker`` is the Dask worker's address).
    """
    with _PROCESS_LOCK:
        name = _worker_name()
        sharing = task.get("workers_per_host", {}).get(_host(name), 1)
        return execute_task(task, worker=name, threads=max(1, usable_cpus() // sharing))


def _require_distributed():
    try:
        import distributed
    except ImportError:
        raise InputError("running on a Dask cluster needs dask[distributed]: pip install "
                         "'t1taichi[dask]'") from None
    return distributed


class DaskBackend:
    """Backend submitting each task to a Dask cluster.

    Parameters
    ----------
    scheduler : str, distributed.Client or cluster
        A scheduler address (``"tcp://host:8786"``), a connected client, or a cluster object
        (anything with a ``scheduler_address``, e.g. ``LocalCluster``, ``SLURMCluster``).
    """

    def __init__(self, scheduler):
        self.scheduler = scheduler

    def _client(self):
        distributed = _require_distributed()
        s = self.scheduler
        if isinstance(s, distributed.Client):
            return s, False
        try:
            if isinstance(s, str):
                return distributed.Client(s, timeout="30s"), True
            if hasattr(s, "scheduler_address"):
                return distributed.Client(s), True
        except OSError as err:
            raise InputError(f"cannot connect to the Dask scheduler {s!r}: "
                             f"{one_line(err)}") from None
        raise InputError(f"scheduler = {s!r}: expected an address, a distributed.Client or a "
                         "cluster object")

    def run(self, tasks, on_row):
        """Submit every task; call ``on_row`` here as each finishes (in completion order)."""
        distributed = _require_distributed()
        client, own = self._client()
        token = uuid.uuid4().hex[:8]
        futures = {}
        try:
            per_host: dict[str, int] = {}
            for address in client.scheduler_info().get("workers", {}):
                per_host[_host(address)] = per_host.get(_host(address), 0) + 1
            for task in tasks:
                task = dict(task, workers_per_host=per_host)
                fut = client.submit(run_point_task, task, pure=False,
                                    key=f"t1taichi-point-{task['id']}-{token}")
                futures[fut] = task
            for fut in distributed.as_completed(list(futures)):
                task = futures.pop(fut)
                try:
                    row = fut.result()
                except Exception as err:  # e.g. KilledWorker: that point failed, go on
                    row = failed_row(task, f"dask: {one_line(err)}")
                fut.release()
                on_row(row)
        except BaseException:
            if futures:
                client.cancel(list(futures))
            raise
        finally:
            if own:
                client.close()


def run_sweep_dask(spec: SweepSpec, scheduler, out_dir=None, resume: bool = True,
                   progress: bool = True, retry_failed: bool = False, analysis=None):
    """Run a sweep on a Dask cluster; the same results as :func:`t1taichi.sweep.run_sweep`.

    Parameters
    ----------
    spec : SweepSpec
    scheduler : str, distributed.Client or cluster
        See :class:`DaskBackend`.
    out_dir, resume, progress, retry_failed, analysis
        As for :func:`t1taichi.sweep.run_sweep`.  ``out_dir`` is written by this process
        only; trajectories (``[output] trajectories = true``) are written by the workers, so
        with remote workers it must be on a file system they share.

    Returns
    -------
    SweepResult

    Raises
    ------
    InputError
        Dask is not installed, the scheduler cannot be reached, or another sweep holds the
        output directory.

    Examples
    --------
    >>> from distributed import LocalCluster                              # doctest: +SKIP
    >>> from t1taichi.sweep import load_sweep, run_sweep_dask
    >>> with LocalCluster(n_workers=2, threads_per_worker=1) as cluster:  # doctest: +SKIP
    ...     res = run_sweep_dask(load_sweep("demos/sweeps/tiny.toml"), cluster)
    """
    _require_distributed()
    return orchestrate(spec, DaskBackend(scheduler), out_dir, resume, progress, retry_failed,
                       analysis)
