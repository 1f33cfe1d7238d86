"""Reading HDF5 trajectories: :func:`open_trajectory` and the :class:`Trajectory` it returns.

A reader trusts only ``/n_frames``, so it sees the complete frames of a file that is being
written, or that a killed writer left; the layout and the commit protocol are described in
:mod:`t1taichi.io.schema`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from t1taichi.errors import InputError
from t1taichi.events import EVENT_DTYPE
from t1taichi.io.filecheck import check_superblock, hdf5_reason
from t1taichi.io.schema import FORMAT_NAME, SCHEMA_VERSION, Layout, attr_value

__all__ = ["Trajectory", "open_trajectory"]


def open_trajectory(path: str | os.PathLike) -> Trajectory:
    """Open a trajectory written by :class:`~t1taichi.io.Recorder` (also while it is being written).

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
            raise InputError(f"{path}: cannot be read ({hdf5_reason(err)})") from None
        if not is_hdf5:
            raise InputError(f"{path}: not an HDF5 file (no HDF5 signature)")
        try:
            being_written = check_superblock(path)
            # SWMR reads retry failed metadata reads (a live writer may be mid-flush): only
            # worth it for a file that a writer holds, or held when it was killed.
            if being_written:
                return h5py.File(path, "r", libver="latest", swmr=True)
            return h5py.File(path, "r")
        except OSError as err:
            raise InputError(f"{path}: {_open_problem(err)}") from None

    def _fail(self, what: str, err: BaseException) -> InputError:
        return InputError(f"{self.path}: corrupt trajectory: {what} "
                          f"({hdf5_reason(err)})")

    def _load_header(self) -> None:
        f, path = self._file, self.path
        try:
            attrs = {k: attr_value(v) for k, v in f.attrs.items()}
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
            self._layout = Layout.from_json(attrs["layout"])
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
                             f"({hdf5_reason(err)})") from None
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
                             f"({hdf5_reason(err)})") from None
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
        """The complete frames in order, equal to ``self[0], self[1], ...``.

        Frames are read in groups that hold at most :attr:`READ_BYTES` of array data: each
        array is read once per group and cut into its frames, which costs a fraction of
        reading the frames one at a time (an HDF5 read per array per frame).
        """
        return self.frames(0)

    def frames(self, start: int = 0, stop: int | None = None) -> Iterator[dict[str, Any]]:
        """Frames ``start`` ... ``stop - 1`` in order, read in groups as :meth:`__iter__`.

        Parameters
        ----------
        start, stop : int
            0 <= start <= stop <= len(self); ``stop=None`` means ``len(self)``.

        Raises
        ------
        IndexError
            If the range is not within the complete frames.
        """
        stop = self._n if stop is None else int(stop)
        if not 0 <= int(start) <= stop <= self._n:
            raise IndexError(f"frames {start}...{stop} are not within the {self._n} complete "
                             f"frames of {self.path}")
        return self._frames(int(start), stop)

    def _frames(self, i: int, stop: int) -> Iterator[dict[str, Any]]:
        while i < stop:
            j = min(stop, self._group_end(i))
            yield from self._read_group(i, j)
            i = j

    #: Array bytes that :meth:`__iter__` reads in one group of frames.
    READ_BYTES = 16 << 20

    def _group_end(self, i: int) -> int:
        """The end of the group of frames that starts at frame i (at least one frame)."""
        size = 0
        for key, index in self._index.items():
            ds = self._data_ds[key]
            size = size + index[i:, 1] * (ds.dtype.itemsize * int(np.prod(ds.shape[1:])))
        return i + max(1, int(np.searchsorted(np.cumsum(size), self.READ_BYTES, "right")))

    def _read_group(self, i: int, j: int) -> Iterator[dict[str, Any]]:
        """Frames i ... j - 1, each array read once (see :meth:`__iter__`)."""
        arrays = {}
        for key in self._layout.arrays:
            start, count = self._index[key][i:j, 0], self._index[key][i:j, 1]
            lo, hi = int(start.min()), int((start + count).max())
            try:
                if hi - lo <= 2 * int(count.sum()) + 1024:
                    block = self._data_ds[key][lo:hi]
                    arrays[key] = [block[a - lo:a - lo + c].copy()
                                   for a, c in zip(start, count, strict=True)]
                else:  # the frames share rows recorded long before: read them one by one
                    arrays[key] = [self._data_ds[key][a:a + c]
                                   for a, c in zip(start, count, strict=True)]
            except (OSError, RuntimeError, ValueError) as err:
                raise self._fail(f"frames {i}-{j - 1}: data/{key} unreadable", err) from None
        for k in range(j - i):
            yield {key: (self._scalars[key][i + k] if key in self._scalars
                         else arrays[key][k]) for key in self.keys}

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

def _open_problem(err: BaseException) -> str:
    reason = hdf5_reason(err)
    lowered = reason.lower()
    if "truncated" in lowered:
        return f"truncated: the file is shorter than its HDF5 superblock records ({reason})"
    if "open for swmr writing" in lowered or "already open for write" in lowered:
        return ("was left open by a writer that was not in SWMR mode and cannot be read "
                f"safely ({reason})")
    return f"corrupt or unreadable HDF5 file ({reason})"
