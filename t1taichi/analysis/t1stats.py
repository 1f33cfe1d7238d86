"""T1 statistics from the event log (SPEC §3.4, §5; paper Figs. 3A/C/D, 6B, S4).

The event log (:data:`t1taichi.events.EVENT_DTYPE`) records every collapse, forward split (a
real T1: ``cells[:2]`` lost contact, ``cells[2:]`` gained it) and backward split (the vertex
resolved back; no neighbour change).  Only forward splits are T1s.

Flicker filter
--------------
A four-fold vertex can split and re-collapse every few steps for hundreds of t* (SPEC §5), so
the raw log holds 10⁴–3×10⁴ forward records against ≈ 100–150 net neighbour exchanges.  The
filter walks the forward T1s in time order, keeping for each quadruple of cells a stack of
the exchanges that are still standing.  A forward T1 that *reverses* the top one (it separates
the pair that one joined, i.e. the same four cells swap back) within ``window`` t* of it
cancels it: both are dropped.  Otherwise it is kept and pushed.  So forward–reverse–forward
within the window counts **once** (the last one), and outside the window every exchange counts;
the kept set is the net neighbour exchanges resolved to the window.  Collapses and backward
splits are never T1s (that churn is counted, not filtered).

Hexagonal inclusion
-------------------
Of the four active cells, the two that share the central junction each touch the three others;
the two at its ends touch two (:func:`t1taichi.frame.inclusion_cells`, re-exported here
with :class:`~t1taichi.frame.InclusionCells`).  The *central T1* is a forward T1
whose lost pair is that central pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t1taichi.events import BACKWARD, COLLAPSE, EVENT_DTYPE, FORWARD
from t1taichi.frame import InclusionCells, inclusion_cells

__all__ = [
    "DEFAULT_FLICKER_WINDOW",
    "FlickerResult",
    "InclusionCells",
    "T1Record",
    "central_t1",
    "filter_flicker",
    "first_t1",
    "forward_t1s",
    "inclusion_cells",
    "orientation_histogram",
    "t1_orientations",
]

#: Default flicker window (t*): ≫ the 1–3 steps (0.01–0.03 t*) between flickers, and
#: shorter than τ_v = 20 t*, the time a real new junction takes to grow and could shrink back.
DEFAULT_FLICKER_WINDOW = 5.0


def _as_events(events) -> np.ndarray:
    if events is None:
        return np.zeros(0, EVENT_DTYPE)
    events = np.asarray(events)
    missing = {"t", "kind", "cells"} - set(events.dtype.names or ())
    if missing:
        raise ValueError(f"events lack the field(s) {sorted(missing)}; expected EVENT_DTYPE")
    return events


def forward_t1s(events) -> np.ndarray:
    """The forward splits (real T1s) of an event log, in time order, (n,) ``EVENT_DTYPE``."""
    ev = _as_events(events)
    fwd = ev[ev["kind"] == FORWARD]
    order = np.lexsort((np.arange(len(fwd)), fwd["t"]))   # stable by time
    return fwd[order]


@dataclass(frozen=True)
class FlickerResult:
    """Outcome of :func:`filter_flicker`.

    Attributes
    ----------
    window : float
        The window, t*.
    forward : (n_raw,) EVENT_DTYPE
        All forward T1s, in time order.
    kept : (n_raw,) bool
        Which of them survive the filter.
    n_collapse, n_backward : int
        Collapses and backward splits in the log (the churn that is not a T1).
    """

    window: float
    forward: np.ndarray
    kept: np.ndarray
    n_collapse: int
    n_backward: int

    @property
    def n_raw(self) -> int:
        """Forward T1 records before filtering."""
        return int(len(self.forward))

    @property
    def n_filtered(self) -> int:
        """Forward T1s after filtering (net neighbour exchanges)."""
        return int(np.count_nonzero(self.kept))

    @property
    def events(self) -> np.ndarray:
        """The kept forward T1s, (n_filtered,) ``EVENT_DTYPE``."""
        return self.forward[self.kept]

    @property
    def dropped(self) -> np.ndarray:
        """The cancelled forward T1s (flickers), ``EVENT_DTYPE``."""
        return self.forward[~self.kept]


def filter_flicker(events, window: float = DEFAULT_FLICKER_WINDOW) -> FlickerResult:
    """Drop back-and-forth T1s of the same four cells within ``window`` (module docstring).

    Parameters
    ----------
    events : (n,) EVENT_DTYPE
        An event log (any kinds; only forward splits are filtered).
    window : float
        Largest time between a T1 and its reversal for both to be dropped, t*; 0 keeps
        everything but exact same-time reversals.

    Returns
    -------
    FlickerResult

    Examples
    --------
    >>> from t1taichi.events import FORWARD
    >>> ev = np.zeros(3, EVENT_DTYPE)
    >>> ev["kind"] = FORWARD; ev["t"] = [1.0, 1.01, 1.02]
    >>> ev["cells"] = [(0, 1, 2, 3), (2, 3, 0, 1), (0, 1, 2, 3)]
    >>> r = filter_flicker(ev, window=1.0)
    >>> r.n_raw, r.n_filtered, float(r.events["t"][0])
    (3, 1, 1.02)
    """
    if not (np.isfinite(window) and window >= 0):
        raise ValueError(f"flicker window must be a finite number >= 0, got {window!r}")
    ev = _as_events(events)
    fwd = forward_t1s(ev)
    kept = np.ones(len(fwd), bool)
    cells = np.asarray(fwd["cells"], dtype=np.int64)
    lost = np.sort(cells[:, :2], axis=1).tolist()
    gained = np.sort(cells[:, 2:], axis=1).tolist()
    quads = np.sort(cells, axis=1).tolist()
    times = fwd["t"].tolist()
    standing: dict[tuple, list] = {}
    for i in range(len(fwd)):
        stack = standing.setdefault(tuple(quads[i]), [])
        if stack:
            j = stack[-1]
            if gained[j] == lost[i] and lost[j] == gained[i] and times[i] - times[j] <= window:
                stack.pop()
                kept[i] = kept[j] = False
                continue
        stack.append(i)
    return FlickerResult(float(window), fwd, kept,
                         int(np.count_nonzero(ev["kind"] == COLLAPSE)),
                         int(np.count_nonzero(ev["kind"] == BACKWARD)))


@dataclass(frozen=True)
class T1Record:
    """One T1, as reported by :func:`first_t1` and :func:`central_t1`.

    Attributes
    ----------
    t : float
        Time of the split, t*.
    time_from_activation : float
        ``t − t_pull``, t* (τ_c for the central T1).
    lost, gained : tuple of int
        The cell pairs that lost and gained contact.
    angle_junction_lost, angle_junction_new, angle_link_lost, angle_link_new : float
        Orientations, radians in [0, π).
    """

    t: float
    time_from_activation: float
    lost: tuple
    gained: tuple
    angle_junction_lost: float
    angle_junction_new: float
    angle_link_lost: float
    angle_link_new: float

    @classmethod
    def of(cls, record, t_pull: float) -> T1Record:
        cells = [int(c) for c in record["cells"]]
        return cls(float(record["t"]), float(record["t"]) - float(t_pull),
                   tuple(sorted(cells[:2])), tuple(sorted(cells[2:])),
                   *(float(record[k]) for k in ("angle_junction_lost", "angle_junction_new",
                                                "angle_link_lost", "angle_link_new")))

    def to_dict(self) -> dict:
        """JSON-ready dict (NaN angles as None)."""
        out = {}
        for k, v in self.__dict__.items():
            if isinstance(v, float) and not np.isfinite(v):
                v = None
            out[k] = list(v) if isinstance(v, tuple) else v
        return out


def first_t1(t1s, t_pull: float = 0.0) -> T1Record | None:
    """The first T1 at or after activation.

    Parameters
    ----------
    t1s : (n,) EVENT_DTYPE
        Forward T1s in time order (e.g. :attr:`FlickerResult.events`, or
        :func:`forward_t1s` for the raw list).
    t_pull : float
        Activation time, t*.

    Returns
    -------
    T1Record or None
    """
    t1s = _as_events(t1s)
    after = t1s[(t1s["kind"] == FORWARD) & (t1s["t"] >= t_pull)]
    return T1Record.of(after[0], t_pull) if len(after) else None


def central_t1(t1s, central_pair, t_pull: float = 0.0) -> T1Record | None:
    """The first T1 at or after activation whose lost pair is the central pair.

    Parameters
    ----------
    t1s : (n,) EVENT_DTYPE
        Forward T1s in time order.
    central_pair : (int, int)
        The two cells sharing the central junction (:func:`inclusion_cells`).
    t_pull : float
        Activation time, t*; ``time_from_activation`` of the result is τ_c.

    Returns
    -------
    T1Record or None
    """
    t1s = _as_events(t1s)
    pair = sorted(int(c) for c in central_pair)
    lost = np.sort(np.asarray(t1s["cells"])[:, :2], axis=1) if len(t1s) else np.zeros((0, 2))
    hit = ((t1s["kind"] == FORWARD) & (t1s["t"] >= t_pull) & (lost[:, 0] == pair[0])
           & (lost[:, 1] == pair[1]))
    idx = np.flatnonzero(hit)
    return T1Record.of(t1s[idx[0]], t_pull) if len(idx) else None


def t1_orientations(t1s, which: str = "junction") -> tuple[np.ndarray, np.ndarray]:
    """Orientations of the lost and new junctions (or cell–cell links) of T1s.

    Parameters
    ----------
    t1s : (n,) EVENT_DTYPE
        Forward T1s.
    which : {"junction", "link"}
        Junctions (the edge that shrank and the edge that grew) or links (the centroid–centroid
        lines that disappeared and appeared; these are roughly perpendicular to the junctions).

    Returns
    -------
    lost, new : (k,) float64
        Radians in [0, π), NaN records dropped.
    """
    if which not in ("junction", "link"):
        raise ValueError(f"which must be 'junction' or 'link', not {which!r}")
    t1s = _as_events(t1s)
    lost = np.asarray(t1s[f"angle_{which}_lost"], dtype=np.float64)
    new = np.asarray(t1s[f"angle_{which}_new"], dtype=np.float64)
    return np.mod(lost[np.isfinite(lost)], np.pi), np.mod(new[np.isfinite(new)], np.pi)


def orientation_histogram(angles, n_bins: int = 18) -> tuple[np.ndarray, np.ndarray]:
    """Histogram of orientations over [0, π).

    Bins are centred on 0 and on multiples of π/n_bins, so horizontal (0 ≡ π) and vertical
    (π/2, for even n_bins) orientations each fall in the middle of one bin.

    Parameters
    ----------
    angles : (k,) float64
        Radians (taken modulo π).
    n_bins : int

    Returns
    -------
    centres : (n_bins,) float64
        Bin centres, radians in [0, π).
    counts : (n_bins,) int64
    """
    width = np.pi / n_bins
    a = np.mod(np.asarray(angles, dtype=np.float64) + 0.5 * width, np.pi)
    idx = np.minimum((a // width).astype(np.int64), n_bins - 1)
    return np.arange(n_bins) * width, np.bincount(idx, minlength=n_bins)
