"""The topology event log (SPEC §3.4): one record per collapse or split.

Events are kept as a numpy structured array (``EVENT_DTYPE``) so that logs of 10⁴–10⁵ raw
records (flickering four-fold vertices, SPEC §5) stay cheap to record, store and filter.
Angles are in radians in [0, π) (orientations, not directions), NaN where not applicable
(a collapse creates no junction; a backward split creates no new cell-centre link).
"""

from __future__ import annotations

import numpy as np

__all__ = ["EVENT_DTYPE", "COLLAPSE", "FORWARD", "BACKWARD", "KIND_NAMES", "EventLog"]

COLLAPSE, FORWARD, BACKWARD = 0, 1, 2
KIND_NAMES = ("collapse", "forward", "backward")

#: ``cells`` holds the four cells of the four-fold vertex: the two that shared the lost
#: junction (or that separate after the split) first, then the two at its ends.
EVENT_DTYPE = np.dtype([
    ("step", np.int64),
    ("t", np.float64),
    ("kind", np.int8),
    ("vertex", np.int32),
    ("cells", np.int32, (4,)),
    ("angle_junction_lost", np.float64),
    ("angle_junction_new", np.float64),
    ("angle_link_lost", np.float64),
    ("angle_link_new", np.float64),
])


class EventLog:
    """Append-only log of topology events with amortised O(1) appends.

    Examples
    --------
    >>> log = EventLog()
    >>> log.append(step=10, t=0.1, kind=COLLAPSE, vertex=3, cells=(0, 1, 2, 3))
    >>> len(log), int(log.array["kind"][0])
    (1, 0)
    """

    def __init__(self, records: np.ndarray | None = None):
        records = np.zeros(0, EVENT_DTYPE) if records is None else np.asarray(records)
        if records.dtype != EVENT_DTYPE:
            raise ValueError(f"event records have dtype {records.dtype}, expected "
                             f"{EVENT_DTYPE}")
        self._buf = np.array(records, dtype=EVENT_DTYPE)
        self._n = len(records)
        self._read_only = False

    def prefix(self, n: int) -> EventLog:
        """The log as it was when it held ``n`` records: a read-only log sharing this one's
        records (what an observer handed a past frame sees,
        :class:`t1taichi.observers.FrameView`)."""
        if not 0 <= n <= self._n:
            raise ValueError(f"a prefix of {n} records of a log of {self._n}")
        view = EventLog.__new__(EventLog)
        view._buf, view._n, view._read_only = self._buf, int(n), True
        return view

    def append(self, *, step, t, kind, vertex, cells, angle_junction_lost=np.nan,
               angle_junction_new=np.nan, angle_link_lost=np.nan, angle_link_new=np.nan):
        """Add one record."""
        if self._read_only:
            raise ValueError("this event log is a read-only prefix of another (EventLog.prefix)")
        if self._n == len(self._buf):
            grown = np.zeros(max(64, 2 * len(self._buf)), EVENT_DTYPE)
            grown[: self._n] = self._buf[: self._n]
            self._buf = grown
        self._buf[self._n] = (step, t, kind, vertex, cells, angle_junction_lost,
                              angle_junction_new, angle_link_lost, angle_link_new)
        self._n += 1

    def __len__(self) -> int:
        return self._n

    @property
    def array(self) -> np.ndarray:
        """The records so far, (n,) of ``EVENT_DTYPE`` (a view: do not modify)."""
        return self._buf[: self._n]

    def since(self, start: int) -> np.ndarray:
        """Records ``start, start+1, …`` (a copy)."""
        return self._buf[start: self._n].copy()

    def count(self, kind: int) -> int:
        """Number of records of one kind."""
        return int(np.count_nonzero(self.array["kind"] == kind))
