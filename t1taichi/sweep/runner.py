"""Running a sweep's points on local worker processes, with incremental, resumable results.

Layout of a sweep's output directory (docs/SWEEPS.md)::

    <out>/sweep.json          the sweep as read (provenance)
    <out>/points.jsonl        one JSON row per finished point, appended and flushed per point
    <out>/results.csv         the tidy table, one row per point in sweep order (rewritten
                              from points.jsonl at the end of every invocation)
    <out>/trajectories/<id>.h5   with [output] trajectories = true

(:mod:`t1taichi.sweep.table` reads and writes the two files of rows.)  Only the parent
process writes ``points.jsonl``; workers return rows.  A sweep killed at any moment leaves
every finished point in ``points.jsonl`` (a half-written last line is dropped when the
sweep resumes), and the next invocation runs only the points that have no row.

Worker processes are started with the ``spawn`` method (Taichi is initialised once per
process and must not be inherited through ``fork``); each initialises Taichi at its first
point and then runs many points (:func:`t1taichi.sweep.point.execute_task`).  A worker process
that dies gives a failed row for the point it held and is replaced.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import socket
import time
from collections import deque
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path

from t1taichi.errors import InputError
from t1taichi.sweep.point import execute_task, failed_row, group_tasks, make_tasks
from t1taichi.sweep.spec import SweepSpec
from t1taichi.sweep.table import ResultStore, json_ready

__all__ = ["run_sweep", "SweepResult", "orchestrate", "usable_cpus", "InProcess", "LocalPool"]


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask, e.g. a SLURM allocation)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# --- results ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out_dir, table : Path
        The output directory and its ``results.csv``.
    rows : list of dict
        One row per point, in sweep order (points not yet run are absent).
    n_points, n_ok, n_failed : int
        Over all rows.
    n_run : int
        Points run by this invocation.
    n_reused : int
        Points whose row came from an earlier invocation.
    n_stale : int
        Rows in ``points.jsonl`` of points no longer in the sweep (kept there, left out of
        the table).
    wall_time_s : float
    """

    out_dir: Path
    table: Path
    rows: list
    n_points: int
    n_ok: int
    n_failed: int
    n_run: int
    n_reused: int
    n_stale: int
    wall_time_s: float

    @property
    def failed(self) -> list[dict]:
        """The rows with status "failed"."""
        return [r for r in self.rows if r.get("status") != "ok"]


# --- orchestration ------------------------------------------------------------------------------
class _DirLock:
    """An exclusive lock on ``<out>/.lock`` (released when the process dies)."""

    def __init__(self, out_dir: Path):
        self.path = out_dir / ".lock"
        self._fh = None

    def __enter__(self):
        self._fh = open(self.path, "a+")  # closed in __exit__
        try:
            import fcntl
        except ImportError:  # not on Windows: no protection against two sweeps
            return self
        try:
            fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.close()
            raise InputError(f"another sweep is writing to {self.path.parent} (it holds "
                             f"{self.path}); wait for it or choose another -o") from None
        return self

    def __exit__(self, *exc):
        self._fh.close()


def default_out_dir(spec: SweepSpec) -> Path:
    """``out/sweeps/<name>`` under the working directory."""
    return Path("out") / "sweeps" / spec.name


def orchestrate(spec: SweepSpec, backend, out_dir=None, resume: bool = True,
                progress: bool = True, retry_failed: bool = False, analysis=None
                ) -> SweepResult:
    """Run the points of ``spec`` that have no row yet on ``backend`` and write the table.

    ``backend.run(tasks, on_row)`` runs the tasks anywhere and calls ``on_row(result)`` in this
    process once per task, in any order, with its row (a group task of ``spec.pack``: its
    list of rows); this function records each row as it arrives.
    """
    from t1taichi import __version__

    t0 = time.perf_counter()
    out = Path(out_dir) if out_dir is not None else default_out_dir(spec)
    out.mkdir(parents=True, exist_ok=True)
    with _DirLock(out):
        tmp = out / "sweep.json.tmp"
        tmp.write_text(json.dumps({"sweep": json_ready(spec.to_dict()),
                                   "t1taichi_version": __version__}, indent=2) + "\n")
        os.replace(tmp, out / "sweep.json")
        store = ResultStore(out, resume=resume)
        try:
            tasks = make_tasks(spec, out, analysis=analysis, resume=resume)
            ids = [t["id"] for t in tasks]
            done = store.finished(retry_failed)
            todo = [t for t in tasks if t["id"] not in done]
            n_reused = len(tasks) - len(todo)
            bar = _bar(progress, spec, len(tasks), n_reused, store, ids)
            counts = {"run": 0}

            def on_row(result):
                rows = result if isinstance(result, list) else [result]
                for row in rows:
                    store.append(row)
                counts["run"] += len(rows)
                if bar is not None:
                    bar.set_postfix_str(_tally(store, ids))
                    bar.update(len(rows))

            try:
                if todo:
                    backend.run(group_tasks(todo, spec.pack), on_row)
            finally:
                if bar is not None:
                    bar.close()
                store.write_table(ids)
        finally:
            store.close()
    rows = [store.rows[i] for i in ids if i in store.rows]
    ok = sum(r.get("status") == "ok" for r in rows)
    return SweepResult(out_dir=out, table=store.table, rows=rows, n_points=len(tasks),
                       n_ok=ok, n_failed=len(rows) - ok, n_run=counts["run"],
                       n_reused=n_reused, n_stale=len(set(store.rows) - set(ids)),
                       wall_time_s=time.perf_counter() - t0)


def _tally(store: ResultStore, ids: list[str]) -> str:
    st = [store.rows[i].get("status") for i in ids if i in store.rows]
    return f"ok={st.count('ok')} failed={len(st) - st.count('ok')}"


def _bar(progress, spec, total, initial, store, ids):
    if not progress:
        return None
    from t1taichi.progress import CountProgress

    bar = CountProgress(spec.name, total=total, unit="pt", initial=initial)
    bar.set_postfix_str(_tally(store, ids), refresh=True)
    return bar


def run_sweep(spec: SweepSpec, workers: int | None = None, out_dir=None, resume: bool = True,
              progress: bool = True, retry_failed: bool = False, analysis=None,
              threads: int | None = None) -> SweepResult:
    """Run a sweep on local worker processes.

    Parameters
    ----------
    spec : SweepSpec
        From :func:`t1taichi.sweep.load_sweep`.
    workers : int, optional
        Worker processes (default: the CPU count, at most the number of points to run).
        0 runs the points in this process (initialising Taichi here; for debugging).
    out_dir : path, optional
        Output directory (default ``out/sweeps/<name>``).
    resume : bool
        Skip points that already have a row in ``out_dir/points.jsonl``; False starts over.
    progress : bool
        A progress bar over points on stderr.
    retry_failed : bool
        Also run again the points whose row says "failed".
    analysis : bool, str or function, optional
        Overrides ``[output] analysis`` (a function must be module-level and importable).
    threads : int, optional
        Taichi CPU threads per worker process (default: the usable CPUs divided by the
        number of workers; a point's ``run.threads`` takes precedence).  Taichi's offline
        kernel cache is per thread count: keep it fixed to reuse compiled kernels.

    Returns
    -------
    SweepResult

    Raises
    ------
    InputError
        If another sweep holds the output directory.

    Examples
    --------
    >>> from t1taichi.sweep import load_sweep, run_sweep                 # doctest: +SKIP
    >>> res = run_sweep(load_sweep("demos/sweeps/tiny.toml"), workers=2)  # doctest: +SKIP
    >>> res.n_ok, res.table                                               # doctest: +SKIP
    (8, PosixPath('out/sweeps/tiny/results.csv'))
    """
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers
                                or workers < 0):
        raise ValueError(f"workers = {workers!r}: expected an integer >= 0")
    if threads is not None and (isinstance(threads, bool) or int(threads) != threads
                                or threads < 1):
        raise ValueError(f"threads = {threads!r}: expected an integer >= 1")
    backend = InProcess(threads) if workers == 0 else LocalPool(workers, threads)
    return orchestrate(spec, backend, out_dir, resume, progress, retry_failed, analysis)


class InProcess:
    """Backend running the tasks one by one in this process."""

    def __init__(self, threads: int | None = None):
        self.threads = threads

    def run(self, tasks, on_row):
        """Run every task here, in order."""
        for task in tasks:
            on_row(execute_task(task, threads=self.threads))


def _worker_main(conn, threads) -> None:
    """A local worker: run the tasks the parent sends until it sends None or goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    name = f"{socket.gethostname()}:{os.getpid()}"
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if task is None:
            return
        row = execute_task(task, worker=name, threads=threads)
        try:
            conn.send(row)
        except (BrokenPipeError, OSError):
            return


class LocalPool:
    """Backend of local worker processes (``spawn``), one task at a time each.

    Parameters
    ----------
    n : int, optional
        Number of processes (default: the CPU count); never more than the tasks.
    threads : int, optional
        Taichi CPU threads per process (default: CPU count // processes, at least 1).
    """

    def __init__(self, n: int | None = None, threads: int | None = None):
        self.n = int(n) if n else usable_cpus()
        self.threads = threads
        self._ctx = mp.get_context("spawn")

    def _spawn(self, threads):
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker_main, args=(child, threads), daemon=True,
                                 name="t1taichi-sweep-worker")
        proc.start()
        child.close()
        return proc, parent

    def run(self, tasks, on_row):
        """Run the tasks, keeping every worker busy; ``on_row`` gets each row here."""
        n = min(self.n, len(tasks))
        threads = self.threads or max(1, usable_cpus() // n)
        pending = deque(tasks)
        slots = [self._spawn(threads) for _ in range(n)]
        busy: dict[int, dict] = {}
        try:
            while pending or busy:
                for i in range(n):
                    if i in busy or not pending:
                        continue
                    if not slots[i][0].is_alive():  # died while idle: replace it
                        slots[i][1].close()
                        slots[i] = self._spawn(threads)
                    busy[i] = pending.popleft()
                    slots[i][1].send(busy[i])
                waitables = {}
                for i in busy:
                    proc, conn = slots[i]
                    waitables[conn] = i
                    waitables[proc.sentinel] = i
                for i in sorted(set(waitables[obj] for obj in wait(list(waitables)))):
                    proc, conn = slots[i]
                    row = None
                    try:
                        if conn.poll():
                            row = conn.recv()
                    except (EOFError, OSError):
                        row = None
                    if row is not None:
                        on_row(row)
                        del busy[i]
                    elif not proc.is_alive():
                        proc.join()
                        on_row(failed_row(busy.pop(i), f"worker process died (exit code "
                                                       f"{proc.exitcode}) while running this "
                                                       "point"))
                        conn.close()
                        slots[i] = self._spawn(threads)
        except BaseException:
            self._stop(slots, wait_s=0.0)  # interrupted: do not wait for running points
            raise
        self._stop(slots)

    @staticmethod
    def _stop(slots, wait_s: float = 10.0) -> None:
        for _, conn in slots:
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        deadline = time.monotonic() + wait_s
        for proc, conn in slots:
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.is_alive():  # still inside a point (interrupted sweep): stop it
                proc.terminate()
                proc.join(5.0)
            conn.close()

