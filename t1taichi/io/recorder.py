"""Writing HDF5 trajectories: the :class:`Recorder` observer.

It writes the layout described in :mod:`t1taichi.io.schema` in SWMR mode and commits each
batch of frames in two flushes (data, then ``/n_frames``), so that a run killed at any moment
leaves a file that :func:`~t1taichi.io.open_trajectory` reads up to its last committed frame.
"""

from __future__ import annotations

import datetime as _dt
import glob
import json
import math
import os
import socket
import time
import weakref
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import h5py
import numpy as np

from t1taichi.errors import InputError
from t1taichi.events import EVENT_DTYPE
from t1taichi.io.config_attr import find_key, first_difference, plain, short
from t1taichi.io.filecheck import check_superblock, hdf5_reason
from t1taichi.io.schema import FORMAT_NAME, RESERVED_ATTRS, SCHEMA_VERSION, Layout, attr_value
from t1taichi.io.trajectory import open_trajectory

__all__ = ["Recorder"]

_COMPRESSIONS = ("auto", "gzip", "lzf", None)
_GZIP_LEVEL = 4
_MAX_CHUNK_BYTES = 1 << 20   # a frame's array wider than this spans several (own) chunks
_SMALL_CHUNK = 1024          # rows per chunk of the per-frame scalars and of the event log
_INDEX_CHUNK = 512           # frames per chunk of /index/<array>
_BUFFER_FRAMES = 256         # a recorder commits when this many frames wait ...
_BUFFER_BYTES = 64 << 20     # ... or when their new rows take this much memory

# Recorders of this process that hold a file, by resolved path (a second one must not open it).
_OPEN_RECORDERS: weakref.WeakValueDictionary[str, Recorder] = weakref.WeakValueDictionary()


class Recorder:
    """Observer that records frames and the event log of a simulation to an HDF5 file.

    The simulation calls :meth:`start` once before its first step and the recorder (``rec(sim)``)
    after every step whose number is a multiple of :attr:`every` (and at the end of each phase);
    the recorder does not check the trigger, it records the frame it is given.  :meth:`start`
    records the initial state as the first frame (committed before it returns) unless the file
    already ends at that step (a resumed run).

    Frames are buffered and committed a batch at a time: a frame is committed before the call
    that records it returns if ``commit_interval`` seconds have passed since the last commit
    (or the buffer is full), and otherwise with a later frame, by :meth:`flush` or by
    :meth:`close`.  A run killed at any moment (SIGKILL included) leaves a file that
    :func:`open_trajectory` reads up to its last committed frame, so it loses at most the frames
    of the last ``commit_interval`` seconds.  An array equal to the same array of the previous
    frame (the topology between topology changes, the cell types, the external force within a
    phase) is not written again: the frame's index points at the rows already on file.

    Parameters
    ----------
    path : str or path-like
        The HDF5 file to write.
    every : int
        Steps between frames (read by the simulation's trigger; stored as an attribute).
    mode : {"w", "a"}
        "w": write a new file (an existing one is replaced once the first frame is committed).
        "a": resume: append to an existing trajectory after checking its schema version, frame
        layout and configuration against the simulation, and dropping whatever a killed run
        left after its last complete frame (the complete frames are copied into a new file,
        renamed into place).  With no file at ``path``, "a" is "w".
    compression : {"auto", "gzip", "lzf", None}
        Filter of the per-element arrays (with byte shuffling; every one has a Fletcher-32
        checksum).  "auto": gzip for the integer and boolean arrays (the topology, which
        compresses well and is written once per topology change), none for the floating-point
        ones (positions, rest lengths, myosin, tensions change every frame and gzip makes them
        only ≈ 10 % smaller, at several times the cost of the frame; docs/FORMAT.md).
    attrs : dict, optional
        More attributes of the root group (str, numbers, arrays; dicts and lists as JSON).
    commit_interval : float
        Longest time (s) a recorded frame waits in the buffer while frames keep coming; 0
        commits every frame before the call returns.

    Attributes
    ----------
    path : pathlib.Path
    every : int
    frames_only : bool
        True: it reads only the frame and the event log (:mod:`t1taichi.observers`).
    n_frames : int
        Frames committed so far.
    n_recorded : int
        Frames recorded so far: committed or waiting in the buffer.

    Raises
    ------
    InputError
        From :meth:`start`, when the file cannot be resumed (not a trajectory, another schema
        version, other configuration or layout, simulation behind the file) or is being
        written by another live recorder.
    ValueError
        When a frame's layout differs from the first frame's, or its step is not greater than
        the last recorded step.

    Examples
    --------
    >>> with Recorder("run.h5", every=1000) as rec:                  # doctest: +SKIP
    ...     sim = Simulation(tissue, params, observers=[rec])
    ...     sim.run(100_000)
    """

    frames_only = True

    def __init__(self, path: str | os.PathLike, every: int = 100, mode: str = "w",
                 compression: str | None = "auto", attrs: Mapping[str, Any] | None = None,
                 commit_interval: float = 1.0):
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
            raise ValueError(f"every must be a positive integer, not {every!r}")
        if mode not in ("w", "a"):
            raise ValueError(f"mode must be 'w' or 'a', not {mode!r}")
        if compression not in _COMPRESSIONS:
            raise ValueError(f"compression must be one of {_COMPRESSIONS}, not "
                             f"{compression!r}")
        if not (isinstance(commit_interval, (int, float)) and math.isfinite(commit_interval)
                and commit_interval >= 0):
            raise ValueError("commit_interval must be a finite number of seconds >= 0, not "
                             f"{commit_interval!r}")
        attrs = dict(attrs or {})
        clash = sorted(set(attrs) & RESERVED_ATTRS)
        if clash:
            raise ValueError(f"attrs may not set the reserved attribute(s) {clash}")
        self.path = Path(path)
        self.every = int(every)
        self.mode = mode
        self.compression = compression
        self._user_attrs = attrs
        self._file: h5py.File | None = None
        self._closed = False
        self._n = 0
        self._last_step: int | None = None
        self._n_events = 0
        self.commit_interval = float(commit_interval)
        self._pending: list[_Pending] = []
        self._pending_bytes = 0
        self._last_commit = time.monotonic()

    # -- observer interface --------------------------------------------------------------------

    def start(self, sim) -> None:
        """Create (or resume) the file and record the current state as the first frame.

        Parameters
        ----------
        sim : Simulation
            Provides ``snapshot()``, ``events`` (an ``EventLog``), ``step`` and
            ``config_dict()``.

        Raises
        ------
        InputError
            The file cannot be created or replaced, cannot be resumed (see the class), or is
            being written by another live recorder.
        ValueError
            The snapshot holds an entry that cannot be stored (not numeric, or a key with
            ``/``), or lacks the scalars ``t`` and ``step``.
        """
        if self._closed:
            raise RuntimeError("this Recorder is closed")
        if self._file is not None:
            raise RuntimeError("Recorder.start() was already called")
        self._refuse_live_writer()
        snapshot = sim.snapshot()
        layout = Layout.of_frame(snapshot)
        config = plain(sim.config_dict())
        resume = self.mode == "a" and self.path.exists()
        _remove_stale_tmp(self.path)
        tmp = _tmp_path(self.path, socket.gethostname(), os.getpid())
        try:
            if resume:
                self._file = self._resumed_copy(tmp, sim, snapshot, layout, config)
            else:
                self._file = self._new_file(tmp, layout, snapshot, config)
            self._bind(self._file)
            self._file.swmr_mode = True
            step = int(snapshot["step"])
            if self._last_step is None or step > self._last_step:
                self._add(snapshot, sim.events)
                self.flush()
            try:
                os.replace(tmp, self.path)
            except OSError as err:
                raise InputError(f"{self.path}: cannot be replaced ({err.strerror})") from None
        except BaseException:
            if self._file is not None:
                self._file.close()
                self._file = None
            tmp.unlink(missing_ok=True)
            raise
        _OPEN_RECORDERS[str(self.path.resolve())] = self

    def __call__(self, sim) -> None:
        """Record ``sim.snapshot()`` and the events logged since the previous frame.

        Parameters
        ----------
        sim : Simulation
            As for :meth:`start`; its step must be greater than the last recorded one.
        """
        if self._file is None:
            raise RuntimeError("Recorder.start(sim) must be called before recording"
                               if not self._closed else "this Recorder is closed")
        self._add(sim.snapshot(), sim.events)
        if (len(self._pending) >= _BUFFER_FRAMES or self._pending_bytes >= _BUFFER_BYTES
                or time.monotonic() - self._last_commit >= self.commit_interval):
            self.flush()

    def flush(self) -> None:
        """Commit the buffered frames now (a no-op when none waits)."""
        if self._pending:
            self._commit()
        self._last_commit = time.monotonic()

    def close(self) -> None:
        """Commit the buffered frames and close the file (idempotent)."""
        self._closed = True
        if self._file is not None:
            try:
                self.flush()
            finally:
                self._file.close()
                self._file = None

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def n_frames(self) -> int:
        """Frames committed so far."""
        return self._n

    @property
    def n_recorded(self) -> int:
        """Frames recorded so far: committed, or buffered to be committed."""
        return self._n + len(self._pending)

    def __repr__(self) -> str:
        return f"<Recorder {str(self.path)!r}: every {self.every}, {self._n} frames>"

    # -- setup ---------------------------------------------------------------------------------

    def _refuse_live_writer(self) -> None:
        """Refuse a file that a live recorder (this process or another on this host) writes."""
        key = str(self.path.resolve())
        other = _OPEN_RECORDERS.get(key)
        if other is not None and other is not self and other._file is not None:
            raise InputError(f"{self.path}: is being written by another Recorder in this "
                             "process; close it first")
        if not self.path.exists():
            return
        if not self.path.is_file():
            raise InputError(f"{self.path}: exists and is not a regular file; give the path "
                             "of a trajectory file to write")
        try:
            if not check_superblock(self.path):
                return                      # closed cleanly: nobody is writing it
        except (InputError, OSError):
            return                          # not resumable; open_trajectory says why
        try:
            with h5py.File(self.path, "r", libver="latest", swmr=True) as f:
                host, pid = f.attrs.get("writer_host"), f.attrs.get("writer_pid")
        except OSError:
            return                          # not a trajectory in SWMR mode; checked later
        if attr_value(host) == socket.gethostname() and pid is not None \
                and int(pid) != os.getpid() and _alive(int(pid)):
            raise InputError(f"{self.path}: is being written by process {int(pid)} on this "
                             "host; stop it first (or wait for it to finish)")

    def _new_file(self, tmp: Path, layout: Layout, snapshot, config) -> h5py.File:
        f = _create(tmp, self.path)
        try:
            a = f.attrs
            a["format"] = FORMAT_NAME
            a["schema_version"] = np.int64(SCHEMA_VERSION)
            a["t1taichi_version"] = _package_version()
            a["hdf5_version"] = h5py.version.hdf5_version
            a["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
            a["config"] = json.dumps(config, sort_keys=True)
            seed = find_key(config, "seed")
            if isinstance(seed, int) and not isinstance(seed, bool):
                a["seed"] = np.int64(seed)
            scene = config.get("scene") if isinstance(config, dict) else None
            if scene is not None:
                a["scene"] = scene if isinstance(scene, str) else json.dumps(scene,
                                                                             sort_keys=True)
            a["layout"] = layout.to_json()
            a["resumed_at_steps"] = np.zeros(0, np.int64)
            self._write_run_attrs(f)
            self._create_datasets(f, layout, snapshot)
        except BaseException:
            f.close()
            raise
        self._layout = layout
        self._n, self._last_step, self._n_events = 0, None, 0
        self._rows = dict.fromkeys(layout.arrays, 0)
        self._previous = {}
        return f

    def _write_run_attrs(self, f: h5py.File) -> None:
        f.attrs["every"] = np.int64(self.every)
        f.attrs["writer_host"] = socket.gethostname()
        f.attrs["writer_pid"] = np.int64(os.getpid())
        for key, value in self._user_attrs.items():
            if isinstance(value, (Mapping, list, tuple)):
                value = json.dumps(plain(value), sort_keys=True)
            f.attrs[key] = value

    def _create_datasets(self, f: h5py.File, layout: Layout, snapshot) -> None:
        small = {"chunks": (_SMALL_CHUNK,), "maxshape": (None,)}
        counter = f.create_dataset("n_frames", shape=(1,), dtype=np.int64, chunks=(1,),
                                   maxshape=(1,))
        counter[0] = 0           # allocates the chunk now, before SWMR mode
        f.create_dataset("event_count", shape=(0,), dtype=np.int64, **small)
        f.create_dataset("events", shape=(0,), dtype=EVENT_DTYPE, **small)
        group = f.create_group("frame")
        for key, dtype in layout.scalars.items():
            group.create_dataset(key, shape=(0,), dtype=dtype, **small)
        data, index = f.create_group("data"), f.create_group("index")
        for key, (dtype, trailing) in layout.arrays.items():
            row_bytes = dtype.itemsize * int(np.prod(trailing, dtype=np.int64))
            width = _chunk_width(len(snapshot[key]), row_bytes)
            data.create_dataset(key, shape=(0, *trailing), dtype=dtype,
                                chunks=(width, *trailing), maxshape=(None, *trailing),
                                **self._filters(dtype))
            index.create_dataset(key, shape=(0, 2), dtype=np.int64,
                                 chunks=(_INDEX_CHUNK, 2), maxshape=(None, 2))

    def _filters(self, dtype: np.dtype) -> dict:
        """h5py filter arguments of a per-element array of ``dtype``."""
        method = self.compression
        if method == "auto":
            method = None if dtype.kind in "fc" else "gzip"
        filters = {"fletcher32": True}
        if method is not None:
            filters.update(compression=method, shuffle=True)
            if method == "gzip":
                filters["compression_opts"] = _GZIP_LEVEL
        return filters

    def _resumed_copy(self, tmp: Path, sim, snapshot, layout: Layout, config) -> h5py.File:
        """Check that ``sim`` continues the file; copy its complete frames into ``tmp``.

        Reads the open :class:`~t1taichi.io.Trajectory`'s private state (its h5py file, layout,
        row index and event dataset): the reader has already checked them, and the copy needs
        the datasets themselves, which the reader's public interface does not hand out.
        """
        with open_trajectory(self.path) as old:
            where = f"{self.path}: cannot resume"
            diff = old._layout.difference(layout)
            if diff:
                raise InputError(f"{where}: the simulation's frames differ from the file's "
                                 f"({diff})")
            found = first_difference(old.config, json.loads(json.dumps(config)))
            if found:
                key, was, now = found
                raise InputError(f"{where}: configuration key '{key}' differs (file: "
                                 f"{short(was)}, simulation: {short(now)})")
            n = len(old)
            last_step = int(old.steps[-1]) if n else None
            step = int(snapshot["step"])
            if last_step is not None and step < last_step:
                raise InputError(f"{where}: the simulation is at step {step}, behind the "
                                 f"file's last frame (step {last_step}); restart it from "
                                 "that frame")
            n_events = int(old.event_counts[-1]) if n else 0
            log = sim.events.array if sim.events is not None else np.zeros(0, EVENT_DTYPE)
            if len(log) < n_events or (n_events and not _same_record(
                    log[n_events - 1], old._events_ds[n_events - 1])):
                raise InputError(f"{where}: the simulation's event log ({len(log)} events) "
                                 f"does not continue the file's ({n_events} events)")
            src = old._file
            f = _create(tmp, self.path)
            try:
                for key, value in src.attrs.items():
                    f.attrs[key] = value
                for name in ("n_frames", "event_count", "events", "frame", "data", "index"):
                    src.copy(src[name], f, name=name)
                for group in ("frame", "index"):
                    for ds in f[group].values():
                        ds.resize(n, axis=0)
                rows = {}
                for key, ds in f["data"].items():
                    # frames may share rows (an array equal to the previous frame's), so
                    # the data ends after the highest rows any complete frame uses
                    index = old._index[key][:n]
                    ends = _aligned_end(index[:, 0], index[:, 1], ds.chunks[0])
                    rows[key] = int(ends.max()) if n else 0
                    ds.resize(rows[key], axis=0)
                f["event_count"].resize((n,))
                f["events"].resize((n_events,))
                f["n_frames"][0] = n
                resumed = np.append(np.asarray(f.attrs["resumed_at_steps"], np.int64), step)
                f.attrs["resumed_at_steps"] = resumed
                self._write_run_attrs(f)
            except BaseException:
                f.close()
                raise
        self._layout = layout
        self._n, self._last_step, self._n_events = n, last_step, n_events
        self._rows = rows
        self._previous = {}
        return f

    # -- frames --------------------------------------------------------------------------------

    def _bind(self, f: h5py.File) -> None:
        """Keep the datasets at hand (looking them up by name costs more than writing)."""
        self._data = {k: f["data"][k] for k in self._layout.arrays}
        self._chunk = {k: ds.chunks[0] for k, ds in self._data.items()}
        self._index = {k: f["index"][k] for k in self._layout.arrays}
        self._frame = {k: f["frame"][k] for k in self._layout.scalars}
        self._log, self._log_count, self._counter = f["events"], f["event_count"], f["n_frames"]

    def _add(self, snapshot: Mapping[str, Any], events) -> None:
        """Check a frame and place it: rows for the arrays that changed, the buffer for all."""
        arrays, scalars = self._layout.split(snapshot)
        step = int(scalars["step"])
        if self._last_step is not None and step <= self._last_step:
            raise ValueError(f"{self.path}: frame at step {step} refused: the last recorded "
                             f"frame is at step {self._last_step}")
        new_events = (events.since(self._n_events) if events is not None
                      else np.zeros(0, EVENT_DTYPE))
        if new_events.dtype != EVENT_DTYPE:
            raise ValueError(f"events have dtype {new_events.dtype}, expected {EVENT_DTYPE}")
        index, writes = {}, {}
        for key, value in arrays.items():
            previous = self._previous.get(key)
            if previous is not None and (previous[0] is value
                                         or np.array_equal(previous[0], value)):
                index[key] = previous[1]
                # frames that share an array (the frame ring's) compare it once
                self._previous[key] = (value, previous[1])
                continue
            start = self._rows[key]
            index[key] = (start, len(value))
            writes[key] = value
            self._rows[key] = _aligned_end(start, len(value), self._chunk[key])
            self._previous[key] = (value, index[key])
            self._pending_bytes += value.nbytes
        self._pending.append(_Pending(index, writes, scalars, new_events))
        self._last_step = step
        self._n_events += len(new_events)

    def _commit(self) -> None:
        """Write the buffered frames, flush, then count them as complete and flush again.

        Each dataset takes one write per commit: the rows of an array's frames (each starting
        on a chunk boundary, fill values between them) as one block, the index rows, scalars
        and event counts of all frames as one block each.
        """
        frames, first = self._pending, self._n
        last = first + len(frames)
        for key, ds in self._data.items():
            written = [(p.index[key][0], p.writes[key]) for p in frames if key in p.writes]
            if not written:
                continue
            begin, end = written[0][0], self._rows[key]
            if ds.shape[0] < end:
                ds.resize(end, axis=0)
            if len(written) == 1 and len(written[0][1]) == end - begin:
                block = written[0][1]
            else:
                block = np.zeros((end - begin, *ds.shape[1:]), ds.dtype)
                for start, value in written:
                    block[start - begin: start - begin + len(value)] = value
            if len(block):
                ds[begin:end] = block
        for key, ds in self._index.items():
            _put_rows(ds, first, np.array([p.index[key] for p in frames], np.int64))
        for key, ds in self._frame.items():
            _put_rows(ds, first, np.array([p.scalars[key] for p in frames], ds.dtype))
        events = [p.events for p in frames if len(p.events)]
        if events:
            done = self._log.shape[0]
            block = np.concatenate(events)
            self._log.resize((done + len(block),))
            self._log[done:] = block
        counts = np.cumsum([len(p.events) for p in frames], dtype=np.int64)
        _put_rows(self._log_count, first, counts + (self._n_events - counts[-1]))
        self._file.flush()          # (1) the frames' data is on disk ...
        self._counter[0] = last
        self._file.flush()          # (2) ... before the counter that makes them visible
        self._n = last
        self._pending, self._pending_bytes = [], 0


class _Pending(NamedTuple):
    """A recorded frame waiting for its commit."""

    index: dict[str, tuple[int, int]]   # every array's rows (start, count) in /data
    writes: dict[str, np.ndarray]       # the arrays with new rows (the others share rows)
    scalars: dict[str, Any]
    events: np.ndarray                  # logged since the previous frame


def _tmp_path(path: Path, host: str, pid: int) -> Path:
    """Where a recorder builds the file before renaming it to ``path``."""
    return path.with_name(f".{path.name}.{host}.{pid}.tmp")


def _remove_stale_tmp(path: Path) -> None:
    """Delete temporary files that recorders on this host left when they were killed."""
    host, prefix = socket.gethostname(), f".{path.name}."
    try:
        candidates = list(path.parent.glob(f".{glob.escape(path.name)}.*.tmp"))
    except OSError:
        return
    for tmp in candidates:
        owner, _, pid = tmp.name[len(prefix): -len(".tmp")].rpartition(".")
        if owner == host and pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            tmp.unlink(missing_ok=True)


def _create(tmp: Path, path: Path) -> h5py.File:
    """A new file (libver "latest", as SWMR needs) under the temporary name ``tmp``."""
    try:
        return h5py.File(tmp, "w", libver="latest")
    except OSError as err:
        raise InputError(f"{path}: cannot create the file ({hdf5_reason(err)})") from None



def _chunk_width(n_first: int, row_bytes: int) -> int:
    """Rows per chunk of a per-element array: its first frame's count with some headroom."""
    want = n_first + n_first // 8 + 16
    return max(1, min(want, _MAX_CHUNK_BYTES // max(1, row_bytes)))


def _aligned_end(start, count, chunk: int):
    """First row after a frame's rows ``[start, start + count)``, rounded up to a chunk
    (ints, or arrays of frames' starts and counts)."""
    return start + -(-count // chunk) * chunk


def _put_rows(ds: h5py.Dataset, i: int, rows: np.ndarray) -> None:
    """Write rows ``i, i + 1, ...`` of a dataset appended along its first axis (resized)."""
    end = i + len(rows)
    if ds.shape[0] != end:
        ds.resize(end, axis=0)
    ds[i:end] = rows


def _same_record(a, b) -> bool:
    return all(np.array_equal(a[name], b[name], equal_nan=a[name].dtype.kind == "f")
               for name in EVENT_DTYPE.names)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def _package_version() -> str:
    try:
        from t1taichi import __version__
    except ImportError:
        return "unknown"
    return str(__version__)
