"""The HDF5 trajectory schema (SPEC §6): its version, the frame layout, and the file's design.

:class:`~t1taichi.io.recorder.Recorder` writes the file and
:func:`~t1taichi.io.trajectory.open_trajectory` reads it; both check a frame against the
:class:`Layout` stored in it.  The schema is documented in ``docs/FORMAT.md``; this docstring
gives the design.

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

import json
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["SCHEMA_VERSION", "FORMAT_NAME", "RESERVED_ATTRS", "Layout", "attr_value"]

#: Version of the file layout described in ``docs/FORMAT.md``; bumped on any change.
SCHEMA_VERSION = 1
#: Value of the ``format`` attribute of the root group.
FORMAT_NAME = "t1taichi-trajectory"
#: Attributes of the root group that the format defines (a recorder's ``attrs`` may not set).
RESERVED_ATTRS = frozenset({
    "format", "schema_version", "t1taichi_version", "hdf5_version", "created", "config",
    "seed", "scene", "layout", "every", "resumed_at_steps", "writer_host", "writer_pid",
})
_REQUIRED_SCALARS = ("step", "t")


class Layout:
    """The keys, dtypes and trailing shapes of a trajectory's frames (fixed by the first).

    Attributes
    ----------
    arrays : dict of str to (numpy.dtype, tuple of int)
        Dtype and trailing shape (the shape after the first axis) of each per-element array.
    scalars : dict of str to numpy.dtype
        Dtype of each scalar.
    order : list of str
        All keys, in the order of the frame dict.
    """

    def __init__(self, arrays: dict[str, tuple[np.dtype, tuple[int, ...]]],
                 scalars: dict[str, np.dtype], order: list[str]):
        self.arrays = arrays
        self.scalars = scalars
        self.order = order

    @classmethod
    def of_frame(cls, frame: Mapping[str, Any]) -> Layout:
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
        """The layout as the JSON text of the ``layout`` attribute."""
        return json.dumps({
            "order": self.order,
            "arrays": {k: {"dtype": dt.str, "trailing": list(tr)}
                       for k, (dt, tr) in self.arrays.items()},
            "scalars": {k: dt.str for k, dt in self.scalars.items()},
        })

    @classmethod
    def from_json(cls, text: str) -> Layout:
        """The layout stored as ``text`` by :meth:`to_json`."""
        table = json.loads(text)
        arrays = {k: (np.dtype(v["dtype"]), tuple(v["trailing"]))
                  for k, v in table["arrays"].items()}
        scalars = {k: np.dtype(v) for k, v in table["scalars"].items()}
        return cls(arrays, scalars, list(table["order"]))

    def difference(self, other: Layout) -> str | None:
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


def attr_value(value):
    """An attribute value as h5py reads it, as Python: bytes decoded, numpy scalars unwrapped."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.generic):
        return value.item()
    return value
