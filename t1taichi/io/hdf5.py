"""HDF5 trajectories (SPEC §6): the :class:`Recorder` observer writes them, :func:`open_trajectory`
reads them.  The schema is documented in ``docs/FORMAT.md``; this docstring gives the design.

Layout
------
A *frame* is the dict returned by ``Simulation.snapshot()``.  Its zero-dimensional entries
(``t``, ``step``, ``phase``, ...) are *scalars*; every other entry is a *per-element array*
whose first axis (vertices, edges, cells, four-fold vertices, ...) may change length from frame
to frame.  The first frame fixes the layout (keys, dtypes, trailing shapes); a later frame with
a different layout is refused, and so is resuming with one.

=====================  ==========================  ==========================================
``/n_frames``          (1,) int64                  number of complete frames; written last
``/frame/<scalar>``    (N,)                        one value per frame (``t``, ``step``, ...)
``/data/<array>``      (R, *trailing)              the rows of all frames, concatenated
``/index/<array>``     (N, 2) int64                frame i's rows: ``data[start:start + count]``
``/event_count``       (N,) int64                  events recorded up to and including frame i
``/events``            (M,) ``EVENT_DTYPE``        the topology event log, in order
=====================  ==========================  ==========================================

Each frame's rows of ``/data/<array>`` start on a chunk boundary (the chunk length is the first
frame's row count plus some headroom), so a chunk never holds rows of two frames: a frame is
written once, in chunks of its own, and a committed chunk is never written again.  That matters
for compressed data, because HDF5 moves a compressed chunk that is rewritten: with rows packed
back to back, every frame would rewrite the previous frame's last chunk, and in SWMR mode
(which, as measured with HDF5 2.0, does not reuse freed file space) leak its old copy.  The
unused tail of a frame's last chunk holds fill values, which compress away.  Reading frame i
touches only its own chunks.  Every dataset has a single unlimited (first) axis, which HDF5
indexes with an extensible array; a second unlimited axis would need a version-2 B-tree,
which grew the file by about 4 KiB per flushed frame and dataset in SWMR mode.  The small
per-frame datasets and the event log are appended in place: they are not compressed, so HDF5
keeps each of their chunks at one file address and rewrites committed bytes only with their
own values.

Crash safety
------------
The file is written in HDF5 SWMR mode (``libver="latest"``; every object exists before
``swmr_mode`` is switched on).  In SWMR mode the library orders its metadata writes so that the
file on disk is always a valid HDF5 file.  A frame is committed in two steps: (1) its arrays,
scalars and new events are written and the file is flushed; (2) ``/n_frames`` is incremented
and the file is flushed again.  A reader trusts only ``/n_frames``: a process killed between
or during the two steps leaves extra rows beyond the last complete frame, which the reader
ignores and a resumed run truncates.  A new file is built under a temporary name and renamed
into place once SWMR mode is on and its first frame is committed, so the path never names a
half-created file; resuming copies the complete frames into a new file the same way.  The
guarantee covers the writing process being killed (SIGKILL included); it does not cover the
operating system losing its page cache (power loss), which would need ``fsync``.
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
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import h5py
import numpy as np

from t1taichi.errors import InputError
from t1taichi.events import EVENT_DTYPE

__all__ = ["SCHEMA_VERSION", "FORMAT_NAME", "Recorder", "Trajectory", "open_trajectory"]

#: Version of the file layout described in ``docs/FORMAT.md``; bumped on any change.
SCHEMA_VERSION = 1
#: Value of the ``format`` attribute of the root group.
FORMAT_NAME = "t1taichi-trajectory"

_COMPRESSIONS = ("auto", "gzip", "lzf", None)
_GZIP_LEVEL = 4
_MAX_CHUNK_BYTES = 1 << 20   # a frame's array wider than this spans several (own) chunks
_SMALL_CHUNK = 1024          # rows per chunk of the per-frame scalars and of the event log
_INDEX_CHUNK = 512           # frames per chunk of /index/<array>
_BUFFER_FRAMES = 256         # a recorder commits when this many frames wait ...
_BUFFER_BYTES = 64 << 20     # ... or when their new rows take this much memory
_RESERVED_ATTRS = frozenset({
    "format", "schema_version", "t1taichi_version", "hdf5_version", "created", "config",
    "seed", "scene", "layout", "every", "resumed_at_steps", "writer_host", "writer_pid",
})
_REQUIRED_SCALARS = ("step", "t")

# Recorders of this process that hold a file, by resolved path (a second one must not open it).
_OPEN_RECORDERS: weakref.WeakValueDictionary[str, Recorder] = weakref.WeakValueDictionary()


# ---------------------------------------------------------------------------------------------
# Layout: which keys a frame has, and how each is stored


class _Layout:
    """The keys, dtypes and trailing shapes of a trajectory's frames (fixed by the first)."""

    def __init__(self, arrays: dict[str, tuple[np.dtype, tuple[int, ...]]],
                 scalars: dict[str, np.dtype], order: list[str]):
        self.arrays = arrays
        self.scalars = scalars
        self.order = order

    @classmethod
    def of_frame(cls, frame: Mapping[str, Any]) -> _Layout:
        """Layout of a snapshot dict; raises ``ValueError`` for keys that cannot be stored."""
        arrays, scalars, order = {}, {}, []
        for key, value in frame.items():
            if not isinstance(key, str) or not key or "/" in key or key in (".", ".."):
                raise ValueError(f"frame key {key!r} cannot be stored: keys must be non-empty "
                                 "strings without '/'")
            value = np.asarray(value)
            if value.dtype.kind not in "biufc":
                raise ValueError(f"frame entry {key!r} has dtype {value.dtype}: only boolean "
                                 "and numeric arrays and scalars can be stored")
            if value.ndim == 0:
                scalars[key] = value.dtype
            else:
                arrays[key] = (value.dtype, tuple(int(n) for n in value.shape[1:]))
            order.append(key)
        for key in _REQUIRED_SCALARS:
            if key not in scalars:
                raise ValueError(f"a frame needs the scalar {key!r} (keys given: "
                                 f"{', '.join(order)})")
        if scalars["step"].kind not in "iu":
            raise ValueError(f"frame 'step' must be an integer, not {scalars['step']}")
        return cls(arrays, scalars, order)

    def to_json(self) -> str:
        return json.dumps({
            "order": self.order,
            "arrays": {k: {"dtype": dt.str, "trailing": list(tr)}
                       for k, (dt, tr) in self.arrays.items()},
            "scalars": {k: dt.str for k, dt in self.scalars.items()},
        })

    @classmethod
    def from_json(cls, text: str) -> _Layout:
        table = json.loads(text)
        arrays = {k: (np.dtype(v["dtype"]), tuple(v["trailing"]))
                  for k, v in table["arrays"].items()}
        scalars = {k: np.dtype(v) for k, v in table["scalars"].items()}
        return cls(arrays, scalars, list(table["order"]))

    def difference(self, other: _Layout) -> str | None:
        """First difference from ``other`` in words, or ``None`` if both are the same."""
        for key in self.order:
            if key not in other.order:
                return f"frame key {key!r} is missing"
        for key in other.order:
            if key not in self.order:
                return f"frame key {key!r} is new"
        for key in self.order:
            mine = self.arrays.get(key, self.scalars.get(key))
            theirs = other.arrays.get(key, other.scalars.get(key))
            if (key in self.arrays) != (key in other.arrays):
                return f"frame entry {key!r} changed between array and scalar"
            if mine != theirs:
                return f"frame entry {key!r} changed from {_describe(mine)} to " \
                       f"{_describe(theirs)}"
        return None

    def split(self, frame: Mapping[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Check a frame against the layout; return its arrays and its scalars (cast)."""
        if set(frame) != set(self.order):
            missing = [k for k in self.order if k not in frame]
            new = [k for k in frame if k not in self.order]
            raise ValueError(f"frame keys changed (missing: {missing or 'none'}, new: "
                             f"{new or 'none'}); a trajectory's layout is fixed by its first "
                             "frame")
        arrays, scalars = {}, {}
        for key, (dtype, trailing) in self.arrays.items():
            value = np.asarray(frame[key])
            if value.ndim == 0 or value.dtype != dtype or value.shape[1:] != trailing:
                raise ValueError(f"frame entry {key!r} is {value.dtype} {value.shape}, but "
                                 f"the trajectory stores {_describe((dtype, trailing))}")
            arrays[key] = value
        for key, dtype in self.scalars.items():
            value = np.asarray(frame[key])
            if value.ndim != 0 or not np.can_cast(value.dtype, dtype, "same_kind"):
                raise ValueError(f"frame entry {key!r} is {value.dtype} {value.shape}, but "
                                 f"the trajectory stores a {dtype} scalar")
            scalars[key] = value.astype(dtype)
        return arrays, scalars


def _describe(spec) -> str:
    if isinstance(spec, tuple):
        dtype, trailing = spec
        return f"{np.dtype(dtype)} rows of shape {trailing}"
    return f"a {np.dtype(spec)} scalar"


def _chunk_width(n_first: int, row_bytes: int) -> int:
    """Rows per chunk of a per-element array: its first frame's count with some headroom."""
    want = n_first + n_first // 8 + 16
    return max(1, min(want, _MAX_CHUNK_BYTES // max(1, row_bytes)))


# ---------------------------------------------------------------------------------------------
# Configuration attributes


def _plain(value):
    """JSON-compatible copy of ``value`` (numpy scalars and arrays, tuples, paths converted)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"configuration value {value!r} of type {type(value).__name__} cannot be "
                    "written as JSON")


def _find_key(table, name: str):
    """First value stored under ``name`` in a nested dict (depth first), or ``None``."""
    if not isinstance(table, Mapping):
        return None
    if name in table:
        return table[name]
    for value in table.values():
        found = _find_key(value, name)
        if found is not None:
            return found
    return None


def _same(a, b) -> bool:
    """Equality of two plain (JSON) values, with NaN equal to NaN and booleans not numbers."""
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _first_difference(stored, given, where: str = ""):
    """``(key, stored value, given value)`` of the first difference of two plain trees."""
    if isinstance(stored, dict) and isinstance(given, dict):
        for key in list(stored) + [k for k in given if k not in stored]:
            name = f"{where}.{key}" if where else key
            if key not in stored:
                return name, "<absent>", given[key]
            if key not in given:
                return name, stored[key], "<absent>"
            found = _first_difference(stored[key], given[key], name)
            if found:
                return found
        return None
    if isinstance(stored, list) and isinstance(given, list) and len(stored) == len(given):
        for i, (a, b) in enumerate(zip(stored, given, strict=True)):
            found = _first_difference(a, b, f"{where}[{i}]")
            if found:
                return found
        return None
    return None if _same(stored, given) else (where or "<root>", stored, given)


def _short(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# ---------------------------------------------------------------------------------------------
# HDF5 errors to one-line messages


def _hdf5_reason(err: BaseException) -> str:
    """The innermost HDF5 reason of an h5py error, on one line."""
    text = " ".join(str(err).split())
    start, end = text.find("("), text.rfind(")")
    if 0 <= start < end:
        text = text[start + 1: end]
    return text or type(err).__name__


_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_CATCH_UP_SECONDS = 2.0      # how long a writer's file may lag behind its superblock
_WRITE_FLAGS = 0x05          # superblock v3 file consistency flags: open for writing, for SWMR
_SWMR_WRITE_FLAG = 0x04


def _check_superblock(path: Path) -> bool:
    """Refuse a truncated file; return whether a SWMR writer has it open (or was killed).

    HDF5 checks truncation itself, except for a file that a SWMR writer never closed; and a
    SWMR reader of such a file, if it is also truncated, can spend many minutes retrying reads
    of the missing metadata.  The end-of-file address and the file consistency flags sit at
    fixed places in superblocks of versions 2 and 3 (HDF5 file format specification,
    "Superblock"); older versions are left to HDF5.  While a live writer flushes, its
    superblock may record a larger file than there is yet (by the time its flush is done, the
    file has caught up), so a file marked as open for writing gets some time to catch up
    before it is called truncated.

    Raises
    ------
    InputError
        The file is shorter than its superblock records.
    """
    deadline = time.monotonic() + _CATCH_UP_SECONDS
    while True:
        size, (stored, flags) = path.stat().st_size, _superblock(path)
        if stored is None or 0 <= stored <= size:
            return bool(flags & _SWMR_WRITE_FLAG)
        if not flags & _WRITE_FLAGS or time.monotonic() > deadline:
            break
        time.sleep(0.01)
    if stored < 0:
        raise InputError(f"{path}: truncated: the file ends inside its HDF5 superblock")
    raise InputError(f"{path}: truncated: the file has {size} bytes but its HDF5 superblock "
                     f"records {stored} (was it cut off, or copied while being written?)")


def _superblock(path: Path) -> tuple[int | None, int]:
    """(end of file or None; -1: cut inside the superblock, consistency flags) of a file."""
    size = path.stat().st_size
    with path.open("rb") as fh:
        offset = 0
        while offset + 12 <= size:           # the superblock is at 0, 512, 1024, 2048, ...
            fh.seek(offset)
            head = fh.read(12)
            if head[:8] == _SIGNATURE:
                break
            offset = 512 if offset == 0 else 2 * offset
        else:
            return None, 0
        version, width, flags = head[8], head[9], head[11]
        if version < 2 or width not in (2, 4, 8):
            return None, 0
        fields = fh.read(3 * width)
    if len(fields) < 3 * width:
        return -1, flags
    base = int.from_bytes(fields[:width], "little")
    eof = int.from_bytes(fields[2 * width:], "little")
    return (None if eof == (1 << 8 * width) - 1 else base + eof), flags


def _open_problem(err: BaseException) -> str:
    reason = _hdf5_reason(err)
    lowered = reason.lower()
    if "truncated" in lowered:
        return f"truncated: the file is shorter than its HDF5 superblock records ({reason})"
    if "open for swmr writing" in lowered or "already open for write" in lowered:
        return ("was left open by a writer that was not in SWMR mode and cannot be read "
                f"safely ({reason})")
    return f"corrupt or unreadable HDF5 file ({reason})"


# ---------------------------------------------------------------------------------------------
# Reader


def open_trajectory(path: str | os.PathLike) -> Trajectory:
    """Open a trajectory written by :class:`Recorder` (also while it is being written).

    Parameters
    ----------
    path : str or path-like
        The HDF5 file.

    Returns
    -------
    Trajectory
        The complete frames of the file; a context manager, or close it with ``close()``.

    Raises
    ------
    InputError
        The file is missing, not HDF5, truncated, corrupt, or not a t1taichi trajectory of a
        supported schema version; the one-line message names the file and the problem.

    Examples
    --------
    >>> with open_trajectory("run.h5") as traj:                      # doctest: +SKIP
    ...     print(len(traj), traj.times[-1], traj.last_frame()["x"].shape)
    ...     lost = traj.events_until(10)["angle_junction_lost"]
    """
    return Trajectory(path)


class Trajectory:
    """The complete frames, events and configuration of a trajectory file.

    Use :func:`open_trajectory` to make one.  Frames are read on demand: ``traj[i]`` reads
    only frame ``i``'s own chunks.  The per-frame scalars (``times``, ``steps``), row ranges and
    event counts of all frames are read when the file is opened (and by :meth:`refresh`).

    Attributes
    ----------
    path : pathlib.Path
        The file.
    config : dict
        The configuration of the run (``Simulation.config_dict()`` at recording time).
    attrs : dict
        All attributes of the root group (JSON ones as strings), e.g. ``schema_version``,
        ``t1taichi_version``, ``created``, ``seed``, ``scene``.
    keys : list of str
        The keys of every frame dict, in snapshot order.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._file = None
        self._file = self._open_file(self.path)
        try:
            self._load_header()
            # The counter first: everything it counts was on disk before it was written, so
            # datasets opened after reading it are at least as long as it says (SWMR).
            n = self._read_counter()
            self._open_datasets()
            self._load_index(n)
        except BaseException:
            self.close()
            raise

    # -- opening -------------------------------------------------------------------------------

    @staticmethod
    def _open_file(path: Path) -> h5py.File:
        if not path.exists():
            raise InputError(f"{path}: no such file")
        if path.is_dir():
            raise InputError(f"{path}: is a directory, not a trajectory file")
        try:
            is_hdf5 = h5py.is_hdf5(path)
        except OSError as err:
            raise InputError(f"{path}: cannot be read ({_hdf5_reason(err)})") from None
        if not is_hdf5:
            raise InputError(f"{path}: not an HDF5 file (no HDF5 signature)")
        try:
            being_written = _check_superblock(path)
            # SWMR reads retry failed metadata reads (a live writer may be mid-flush): only
            # worth it for a file that a writer holds, or held when it was killed.
            if being_written:
                return h5py.File(path, "r", libver="latest", swmr=True)
            return h5py.File(path, "r")
        except OSError as err:
            raise InputError(f"{path}: {_open_problem(err)}") from None

    def _fail(self, what: str, err: BaseException) -> InputError:
        return InputError(f"{self.path}: corrupt trajectory: {what} "
                          f"({_hdf5_reason(err)})")

    def _load_header(self) -> None:
        f, path = self._file, self.path
        try:
            attrs = {k: _attr_value(v) for k, v in f.attrs.items()}
        except (OSError, RuntimeError, KeyError, ValueError) as err:
            raise self._fail("unreadable attributes", err) from None
        if "schema_version" not in attrs:
            raise InputError(f"{path}: not a t1taichi trajectory (no 'schema_version' "
                             "attribute)")
        version = attrs["schema_version"]
        if attrs.get("format") != FORMAT_NAME:
            raise InputError(f"{path}: not a t1taichi trajectory (format attribute is "
                             f"{attrs.get('format')!r}, expected {FORMAT_NAME!r})")
        if version != SCHEMA_VERSION:
            raise InputError(f"{path}: trajectory schema version {version!r} is not supported "
                             f"(this t1taichi reads version {SCHEMA_VERSION})")
        try:
            self._layout = _Layout.from_json(attrs["layout"])
            self.config = json.loads(attrs.get("config", "{}"))
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(f"{path}: corrupt trajectory: bad 'layout' or 'config' attribute "
                             f"({type(err).__name__}: {err})") from None
        self.attrs = attrs
        self.keys = list(self._layout.order)
        try:
            self._n_frames_ds = f["n_frames"]
        except KeyError as err:
            raise InputError(f"{path}: corrupt trajectory: missing dataset "
                             f"({_hdf5_reason(err)})") from None
        except (OSError, RuntimeError) as err:
            raise self._fail("unreadable dataset", err) from None

    def _read_counter(self) -> int:
        try:
            n = int(self._n_frames_ds[0])
        except (OSError, RuntimeError, ValueError, IndexError) as err:
            raise self._fail("unreadable n_frames", err) from None
        if n < 0:
            raise InputError(f"{self.path}: corrupt trajectory: n_frames = {n}")
        return n

    def _open_datasets(self) -> None:
        f, path = self._file, self.path
        try:
            self._event_count_ds = f["event_count"]
            self._events_ds = f["events"]
            self._scalar_ds = {k: f["frame"][k] for k in self._layout.scalars}
            self._data_ds = {k: f["data"][k] for k in self._layout.arrays}
            self._index_ds = {k: f["index"][k] for k in self._layout.arrays}
        except KeyError as err:
            raise InputError(f"{path}: corrupt trajectory: missing dataset "
                             f"({_hdf5_reason(err)})") from None
        except (OSError, RuntimeError) as err:
            raise self._fail("unreadable dataset", err) from None
        if self._events_ds.dtype != EVENT_DTYPE:
            raise InputError(f"{path}: corrupt trajectory: events have dtype "
                             f"{self._events_ds.dtype}, expected {EVENT_DTYPE}")

    def _load_index(self, n: int) -> None:
        """Read the per-frame scalars, row ranges and event counts of the first n frames."""
        try:
            datasets = [self._event_count_ds, *self._scalar_ds.values(),
                        *self._index_ds.values()]
            short = [ds.name for ds in datasets if ds.shape[0] < n]
            if short:
                raise InputError(f"{self.path}: corrupt trajectory: {n} complete frames "
                                 f"recorded but {short[0]} is shorter")
            self._event_count = self._event_count_ds[:n]
            self._scalars = {k: ds[:n] for k, ds in self._scalar_ds.items()}
            self._index = {k: ds[:n] for k, ds in self._index_ds.items()}
        except (OSError, RuntimeError, ValueError) as err:
            if isinstance(err, InputError):
                raise
            raise self._fail("unreadable frame index", err) from None
        n_events = int(self._event_count[-1]) if n else 0
        if n_events > self._events_ds.shape[0]:
            raise InputError(f"{self.path}: corrupt trajectory: {n_events} events recorded "
                             f"but the event log holds {self._events_ds.shape[0]}")
        for key, index in self._index.items():
            rows = self._data_ds[key].shape[0]
            if n and (int(index.min()) < 0 or int(index.sum(axis=1).max()) > rows):
                raise InputError(f"{self.path}: corrupt trajectory: index/{key} points past "
                                 f"the {rows} rows of data/{key}")
        self._n = n
        self._events = None

    def refresh(self) -> int:
        """Pick up frames committed since the file was opened (while it is being written).

        Returns
        -------
        int
            The number of complete frames now.
        """
        if not self._file.swmr_mode:
            return self._n                  # closed by its writer: nothing more will come
        try:
            self._n_frames_ds.refresh()
            n = self._read_counter()        # before the others: see __init__
            for ds in (self._event_count_ds, self._events_ds, *self._scalar_ds.values(),
                       *self._index_ds.values(), *self._data_ds.values()):
                ds.refresh()
        except (OSError, RuntimeError, ValueError) as err:
            if isinstance(err, InputError):
                raise
            raise self._fail("refresh failed", err) from None
        self._load_index(n)
        return self._n

    # -- frames --------------------------------------------------------------------------------

    def __len__(self) -> int:
        return self._n

    def _frame_number(self, index) -> int:
        """Frame ``index`` (negative from the end) as a number in [0, n_frames).

        Raises
        ------
        IndexError
            If there is no such complete frame.
        """
        i = int(index) + self._n if index < 0 else int(index)
        if not 0 <= i < self._n:
            raise IndexError(f"frame {index} out of range: {self.path} has {self._n} complete "
                             "frames")
        return i

    def __getitem__(self, index: int) -> dict[str, Any]:
        """Frame ``index`` as the snapshot dict it was recorded from.

        Parameters
        ----------
        index : int
            Frame number; negative numbers count from the end.

        Returns
        -------
        dict
            The snapshot's keys in their order: arrays with their dtypes and shapes, scalars
            as numpy scalars of the stored dtype.
        """
        if not isinstance(index, (int, np.integer)):
            raise TypeError(f"frame index must be an integer, not {type(index).__name__}")
        i = self._frame_number(index)
        frame = {}
        for key in self.keys:
            if key in self._scalars:
                frame[key] = self._scalars[key][i]
                continue
            start, count = (int(v) for v in self._index[key][i])
            try:
                frame[key] = self._data_ds[key][start: start + count]
            except (OSError, RuntimeError, ValueError) as err:
                raise self._fail(f"frame {i}: data/{key} unreadable", err) from None
        return frame

    def __iter__(self) -> Iterator[dict[str, Any]]:
        """The complete frames in order, read one at a time."""
        for i in range(self._n):
            yield self[i]

    def last_frame(self) -> dict[str, Any]:
        """The last complete frame (what a resumed run starts from)."""
        if not self._n:
            raise InputError(f"{self.path}: holds no complete frame")
        return self[self._n - 1]

    @property
    def steps(self) -> np.ndarray:
        """Step of every complete frame, (n_frames,) int64."""
        return self._scalars["step"].copy()

    @property
    def times(self) -> np.ndarray:
        """Simulated time of every complete frame, (n_frames,) float64, units of t*."""
        return self._scalars["t"].copy()

    @property
    def event_counts(self) -> np.ndarray:
        """Number of events recorded up to and including each frame, (n_frames,) int64."""
        return self._event_count.copy()

    # -- events --------------------------------------------------------------------------------

    def _read_events(self, n: int) -> np.ndarray:
        try:
            return self._events_ds[:n] if n else np.zeros(0, EVENT_DTYPE)
        except (OSError, RuntimeError, ValueError) as err:
            raise self._fail("event log unreadable", err) from None

    @property
    def events(self) -> np.ndarray:
        """All events up to the last complete frame, (n_events,) of ``EVENT_DTYPE``."""
        if self._events is None:
            self._events = self._read_events(int(self._event_count[-1]) if self._n else 0)
        return self._events

    def events_until(self, index: int) -> np.ndarray:
        """The events that existed when frame ``index`` was recorded.

        Parameters
        ----------
        index : int
            Frame number; negative numbers count from the end.

        Returns
        -------
        (event_counts[index],) ndarray of ``EVENT_DTYPE``
        """
        return self._read_events(int(self._event_count[self._frame_number(index)]))

    # -- lifetime ------------------------------------------------------------------------------

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._file is not None:
            try:
                self._file.close()
            finally:
                self._file = None

    def __enter__(self) -> Trajectory:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<Trajectory {str(self.path)!r}: {self._n} frames>"


def _attr_value(value):
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.generic):
        return value.item()
    return value


# ---------------------------------------------------------------------------------------------
# Writer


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
        clash = sorted(set(attrs) & _RESERVED_ATTRS)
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
        layout = _Layout.of_frame(snapshot)
        config = _plain(sim.config_dict())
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
            if not _check_superblock(self.path):
                return                      # closed cleanly: nobody is writing it
        except (InputError, OSError):
            return                          # not resumable; open_trajectory says why
        try:
            with h5py.File(self.path, "r", libver="latest", swmr=True) as f:
                host, pid = f.attrs.get("writer_host"), f.attrs.get("writer_pid")
        except OSError:
            return                          # not a trajectory in SWMR mode; checked later
        if _attr_value(host) == socket.gethostname() and pid is not None \
                and int(pid) != os.getpid() and _alive(int(pid)):
            raise InputError(f"{self.path}: is being written by process {int(pid)} on this "
                             "host; stop it first (or wait for it to finish)")

    def _new_file(self, tmp: Path, layout: _Layout, snapshot, config) -> h5py.File:
        f = _create(tmp, self.path)
        try:
            a = f.attrs
            a["format"] = FORMAT_NAME
            a["schema_version"] = np.int64(SCHEMA_VERSION)
            a["t1taichi_version"] = _package_version()
            a["hdf5_version"] = h5py.version.hdf5_version
            a["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
            a["config"] = json.dumps(config, sort_keys=True)
            seed = _find_key(config, "seed")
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
                value = json.dumps(_plain(value), sort_keys=True)
            f.attrs[key] = value

    def _create_datasets(self, f: h5py.File, layout: _Layout, snapshot) -> None:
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

    def _resumed_copy(self, tmp: Path, sim, snapshot, layout: _Layout, config) -> h5py.File:
        """Check that ``sim`` continues the file; copy its complete frames into ``tmp``."""
        with open_trajectory(self.path) as old:
            where = f"{self.path}: cannot resume"
            diff = old._layout.difference(layout)
            if diff:
                raise InputError(f"{where}: the simulation's frames differ from the file's "
                                 f"({diff})")
            found = _first_difference(old.config, json.loads(json.dumps(config)))
            if found:
                key, was, now = found
                raise InputError(f"{where}: configuration key '{key}' differs (file: "
                                 f"{_short(was)}, simulation: {_short(now)})")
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
            if previous is not None and np.array_equal(previous[0], value):
                index[key] = previous[1]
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
        raise InputError(f"{path}: cannot create the file ({_hdf5_reason(err)})") from None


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
