"""Time traces of junctions identified by their cell pairs (paper Fig. 3A–C).

Junction indices change at every T1, so a junction is followed by the unordered pair of cells
it separates.  A pair that shares no junction in a frame gives NaN there (before a T1 for the
new junction, after it for the lost one).  Should two cells share two junctions, the first in
the frame's order is reported.

For the hexagonal inclusion (:func:`inclusion_traces`): the *central* junction separates the
central pair (a, b); the T1 replaces it by the *new* junction between the end cells (c, d); the
four *shoulder* junctions separate one central and one end cell, (a, c), (a, d), (b, c), (b, d),
and exist before and after the T1 (paper Fig. 3A: the inner and outer shoulders).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from t1taichi.analysis.t1stats import InclusionCells, inclusion_cells

__all__ = ["InclusionAccumulator", "InclusionTraces", "JunctionTraces", "inclusion_traces",
           "junction_traces", "junction_values"]

_FIELDS = ("length", "l0", "tension")


def junction_values(frame, pairs) -> dict:
    """Length, rest length, tension and both myosins of the junctions of some cell pairs.

    Parameters
    ----------
    frame : dict
        A trajectory frame (``x``, ``edge_vertices``, ``edge_cells``, ``l0``, ``tension``,
        ``myosin``).
    pairs : (k, 2) int
        Cell pairs; the order within a pair fixes the order of the two myosin values.

    Returns
    -------
    dict
        ``exists`` (k,) bool; ``length``, ``l0`` (k,) float64 (a); ``tension`` (k,) float64
        (f*); ``myosin`` (k, 2) float64: on the side of ``pairs[i, 0]``, then ``pairs[i, 1]``.
        NaN where the pair shares no junction.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    ec = np.asarray(frame["edge_cells"], dtype=np.int64)
    ev = np.asarray(frame["edge_vertices"], dtype=np.int64)
    x = np.asarray(frame["x"], dtype=np.float64)
    k = len(pairs)
    out = {"exists": np.zeros(k, bool), "myosin": np.full((k, 2), np.nan)}
    out.update({f: np.full(k, np.nan) for f in _FIELDS})
    n_cells = max(int(ec.max(initial=-1)), int(pairs.max(initial=-1))) + 2
    # keys of the unordered pairs, shifted by one so the outside (−1) maps to 0
    ek = np.sort(ec + 1, axis=1)
    ekeys = ek[:, 0] * n_cells + ek[:, 1]
    pk = np.sort(pairs + 1, axis=1)
    pkeys = pk[:, 0] * n_cells + pk[:, 1]
    order = np.argsort(ekeys, kind="stable")
    found = np.zeros(k, bool)
    pos = np.zeros(k, np.int64)
    if len(order):
        sorted_keys = ekeys[order]
        pos = np.minimum(np.searchsorted(sorted_keys, pkeys), len(order) - 1)
        found = sorted_keys[pos] == pkeys          # leftmost match: the first such junction
    for i in np.flatnonzero(found):
        e = int(order[pos[i]])
        out["exists"][i] = True
        out["length"][i] = float(np.linalg.norm(x[ev[e, 1]] - x[ev[e, 0]]))
        out["l0"][i] = float(frame["l0"][e])
        out["tension"][i] = float(frame["tension"][e])
        m = np.asarray(frame["myosin"][e], dtype=np.float64)
        out["myosin"][i] = m if ec[e, 0] == pairs[i, 0] else m[::-1]
    return out


@dataclass(frozen=True)
class JunctionTraces:
    """Traces of k junctions over n frames.

    Attributes
    ----------
    t : (n,) float64
        Frame times, t*.
    pairs : (k, 2) int64
        The cell pairs, in the order given.
    exists : (n, k) bool
    length, l0 : (n, k) float64
        Units of a; NaN where the junction does not exist.
    tension : (n, k) float64
        Units of f*.
    myosin : (n, k, 2) float64
        On the side of ``pairs[:, 0]``, then of ``pairs[:, 1]``.
    """

    t: np.ndarray
    pairs: np.ndarray
    exists: np.ndarray
    length: np.ndarray
    l0: np.ndarray
    tension: np.ndarray
    myosin: np.ndarray

    def column(self, i: int) -> JunctionTraces:
        """The traces of junction i alone (k = 1)."""
        s = slice(i, i + 1)
        return JunctionTraces(self.t, self.pairs[s], self.exists[:, s], self.length[:, s],
                              self.l0[:, s], self.tension[:, s], self.myosin[:, s])


class _TraceAccumulator:
    def __init__(self, pairs):
        self.pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        self.rows: list[dict] = []
        self.t: list[float] = []

    def add(self, frame) -> None:
        self.t.append(float(frame["t"]))
        self.rows.append(junction_values(frame, self.pairs))

    def result(self) -> JunctionTraces:
        k = len(self.pairs)
        if not self.rows:
            empty = np.zeros((0, k))
            return JunctionTraces(np.zeros(0), self.pairs, empty.astype(bool), empty, empty,
                                  empty, np.zeros((0, k, 2)))
        stack = {key: np.stack([r[key] for r in self.rows]) for key in self.rows[0]}
        return JunctionTraces(np.asarray(self.t), self.pairs, **stack)


def junction_traces(frames: Iterable, pairs: Sequence) -> JunctionTraces:
    """Traces of the junctions between the given cell pairs over a sequence of frames.

    Parameters
    ----------
    frames : iterable of dict
    pairs : (k, 2) int

    Returns
    -------
    JunctionTraces
    """
    acc = _TraceAccumulator(pairs)
    for frame in frames:
        acc.add(frame)
    return acc.result()


@dataclass(frozen=True)
class InclusionTraces:
    """Junction traces of the hexagonal inclusion through its central T1.

    Attributes
    ----------
    cells : InclusionCells
    central : JunctionTraces
        The central junction (a, b); myosin on the sides of a, b.
    new : JunctionTraces
        The junction (c, d) that the central T1 creates; myosin on the sides of c, d.
    shoulders : JunctionTraces
        The four shoulders (central cell, end cell); myosin on the central cell's side, then
        the end cell's.
    """

    cells: InclusionCells
    central: JunctionTraces
    new: JunctionTraces
    shoulders: JunctionTraces

    @property
    def t(self) -> np.ndarray:
        """Frame times, t*."""
        return self.central.t

    def through_t1(self) -> dict:
        """The central junction until it is lost, then the new one (paper Fig. 3B).

        Returns
        -------
        dict
            ``t``, ``length``, ``l0``, ``tension`` (n,), ``myosin`` (n, 2) and ``which``
            (n,) int8: 0 central, 1 new, −1 neither (a four-fold vertex).
        """
        c, n = self.central, self.new
        use_c, use_n = c.exists[:, 0], ~c.exists[:, 0] & n.exists[:, 0]
        out = {"t": self.t, "which": np.where(use_c, 0, np.where(use_n, 1, -1)).astype(np.int8)}
        for key in (*_FIELDS, "myosin"):
            a, b = getattr(c, key)[:, 0], getattr(n, key)[:, 0]
            cond = use_c if a.ndim == 1 else use_c[:, None]
            condn = use_n if a.ndim == 1 else use_n[:, None]
            out[key] = np.where(cond, a, np.where(condn, b, np.nan))
        return out

    def shoulder_stats(self) -> dict:
        """Mean and standard deviation over the four shoulders (NaN-aware; paper Fig. 3C).

        Returns
        -------
        dict
            ``t``; ``<field>_mean`` and ``<field>_std`` (n,) for length, l0, tension;
            ``myosin_mean``, ``myosin_std`` (n, 2) (central side, end side).
        """
        s = self.shoulders
        out = {"t": self.t}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # no shoulder: NaN, not a warning
            for key in (*_FIELDS, "myosin"):
                v = getattr(s, key)
                out[f"{key}_mean"] = np.nanmean(v, axis=1)
                out[f"{key}_std"] = np.nanstd(v, axis=1)
        return out


class InclusionAccumulator:
    """Collects :class:`InclusionTraces` frame by frame (for one-pass analyses)."""

    def __init__(self, cells: InclusionCells):
        self.cells = cells
        a, b = cells.central
        c, d = cells.ends
        self._acc = _TraceAccumulator([(a, b), (c, d), *cells.shoulders])

    def add(self, frame) -> None:
        self._acc.add(frame)

    def result(self) -> InclusionTraces:
        tr = self._acc.result()
        part = [tr.column(i) for i in range(2)]
        shoulders = JunctionTraces(tr.t, tr.pairs[2:], tr.exists[:, 2:], tr.length[:, 2:],
                                   tr.l0[:, 2:], tr.tension[:, 2:], tr.myosin[:, 2:])
        return InclusionTraces(self.cells, part[0], part[1], shoulders)


def inclusion_traces(frames: Sequence, cells: InclusionCells | None = None
                     ) -> InclusionTraces | None:
    """Traces of the central, new and shoulder junctions of a hexagonal inclusion.

    Parameters
    ----------
    frames : sequence of dict
        Frames in time order (a list or a Trajectory).
    cells : InclusionCells, optional
        Found in the first frame with :func:`~t1taichi.analysis.t1stats.inclusion_cells`
        when omitted.

    Returns
    -------
    InclusionTraces or None
        None when the tissue has no hexagonal inclusion.
    """
    it = iter(frames)
    first = next(it, None)
    if first is None:
        return None
    cells = cells if cells is not None else inclusion_cells(first)
    if cells is None:
        return None
    acc = InclusionAccumulator(cells)
    acc.add(first)
    for frame in it:
        acc.add(frame)
    return acc.result()
