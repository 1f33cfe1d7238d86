"""Synthetic inputs for the analysis tests: honeycomb patches, frames, T1s, event logs.

Nothing here uses the simulation engine: frames are built directly from polygons, so every
geometric quantity the tests compare against is known exactly.
"""

from __future__ import annotations

import numpy as np

from t1taichi.config import CellType
from t1taichi.events import BACKWARD, COLLAPSE, EVENT_DTYPE, FORWARD

__all__ = ["BACKWARD", "COLLAPSE", "FORWARD", "FakeTrajectory", "Patch", "SQ3", "central_cells",
           "events", "honeycomb", "write_trajectory"]

SQ3 = np.sqrt(3.0)


class Patch:
    """A mutable polygon patch: vertex positions, per-cell CCW vertex lists, cell types.

    Attributes
    ----------
    x : (V, 2) float64
    cells : list of list of int
    cell_type : (C,) int8
    centres : (C, 2) float64
        The lattice centres of the cells (as built).
    """

    def __init__(self, x, cells, cell_type, centres):
        self.x = np.asarray(x, dtype=np.float64)
        self.cells = [list(c) for c in cells]
        self.cell_type = np.asarray(cell_type, dtype=np.int8)
        self.centres = np.asarray(centres, dtype=np.float64)

    def copy(self) -> Patch:
        return Patch(self.x.copy(), self.cells, self.cell_type.copy(), self.centres.copy())

    def cell_at(self, point) -> int:
        return int(np.argmin(np.linalg.norm(self.centres - np.asarray(point), axis=1)))

    def edges(self):
        """(edge_vertices (E,2), edge_cells (E,2)): edge_cells[e, 0] has the half-edge
        edge_vertices[e, 0] → edge_vertices[e, 1] (it lies on its left), −1 = outside."""
        table = {}
        for c, ids in enumerate(self.cells):
            for k in range(len(ids)):
                u, v = ids[k], ids[(k + 1) % len(ids)]
                key = (min(u, v), max(u, v))
                rec = table.setdefault(key, [key[0], key[1], -1, -1])
                rec[2 if u == key[0] else 3] = c
        arr = np.array(sorted(table.values()), dtype=np.int64)
        return arr[:, :2].astype(np.int32), arr[:, 2:].astype(np.int32)

    def frame(self, t, step=0, phase=2, myosin=None, tension=None, l0_scale=0.9):
        """A frame dict in the trajectory format.

        ``myosin(c, other) -> value`` gives the myosin on the side of cell c of the junction
        it shares with ``other`` (−1 = outside); ``tension(cell_pair, length) -> value``.
        """
        offsets = np.zeros(len(self.cells) + 1, np.int64)
        offsets[1:] = np.cumsum([len(c) for c in self.cells])
        ev, ec = self.edges()
        length = np.linalg.norm(self.x[ev[:, 1]] - self.x[ev[:, 0]], axis=1)
        my = np.full((len(ev), 2), 0.5)
        if myosin is not None:
            for e, (c0, c1) in enumerate(ec):
                my[e] = (myosin(c0, c1) if c0 >= 0 else 0.0,
                         myosin(c1, c0) if c1 >= 0 else 0.0)
        ten = np.full(len(ev), 0.3)
        if tension is not None:
            ten = np.array([tension(tuple(sorted(p)), ln) for p, ln in zip(ec, length,
                                                                           strict=True)])
        return {
            "x": self.x.copy(),
            "cell_offsets": offsets,
            "cell_vertices": np.concatenate([np.asarray(c) for c in self.cells]).astype(np.int32),
            "cell_type": self.cell_type.copy(),
            "edge_vertices": ev,
            "edge_cells": ec,
            "l0": l0_scale * length,
            "myosin": my,
            "tension": ten,
            "f_ext": np.zeros_like(self.x),
            "vertex_pull": np.zeros(len(self.x), np.int8),
            "t": float(t),
            "step": int(step),
            "phase": int(phase),
        }

    def t1(self, cell_a, cell_b, new_length=None):
        """T1 on the junction shared by cells a and b (in place).

        The junction is turned by 90° about its midpoint; a and b lose it, the two cells at
        its ends gain it.  Returns ``(a, b, c, d)``: lost pair, then gained pair.
        """
        shared = [v for v in self.cells[cell_a] if v in self.cells[cell_b]]
        if len(shared) != 2:
            raise ValueError(f"cells {cell_a} and {cell_b} share {len(shared)} vertices")
        ids_a = self.cells[cell_a]
        k = ids_a.index(shared[0])
        # order the junction p → q as a half-edge of cell a (a lies on its left)
        if ids_a[(k + 1) % len(ids_a)] == shared[1]:
            p, q = shared
        else:
            p, q = shared[1], shared[0]
        others = [c for c, ids in enumerate(self.cells)
                  if c not in (cell_a, cell_b) and (p in ids or q in ids)]
        c = next(o for o in others if p in self.cells[o])
        d = next(o for o in others if q in self.cells[o])
        mid = 0.5 * (self.x[p] + self.x[q])
        half = 0.5 * (self.x[q] - self.x[p])
        if new_length is not None:
            half *= new_length / (2.0 * np.linalg.norm(half))
        left = np.array([-half[1], half[0]])            # towards a (left of p → q)
        self.x[p] = mid + left                           # p stays with a, q with b
        self.x[q] = mid - left
        self.cells[cell_a].remove(q)
        self.cells[cell_b].remove(p)
        self._insert(c, have=p, new=q)
        self._insert(d, have=q, new=p)
        return cell_a, cell_b, c, d

    def _insert(self, cell, have, new):
        ids = self.cells[cell]
        k = ids.index(have)
        options = [ids[:k] + [new] + ids[k:], ids[:k + 1] + [new] + ids[k + 1:]]
        self.cells[cell] = max(options, key=lambda o: _area(self.x[o]))


def _area(p):
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def honeycomb(n_half_cols=3, m=2) -> Patch:
    """Flat-topped regular hexagons of side 1, mirror-symmetric about both axes.

    Columns i = −n..n at x = 1.5 i; even columns hold rows j = −m..m+1 at y = √3 (j − ½),
    odd columns rows j = −m..m at y = √3 j.  A horizontal junction lies at the origin between
    the cells at (0, ∓√3/2); its ends touch the cells at (±1.5, 0).  Those four cells are
    active (type 2), the cells touching them buffer (type 1), the rest passive.
    """
    index, x, cells, centres = {}, [], [], []
    for i in range(-n_half_cols, n_half_cols + 1):
        rows = range(-m, m + 2) if i % 2 == 0 else range(-m, m + 1)
        for j in rows:
            cx = 1.5 * i
            cy = SQ3 * (j - 0.5) if i % 2 == 0 else SQ3 * j
            ids = []
            for k in range(6):
                p = (cx + np.cos(np.pi * k / 3), cy + np.sin(np.pi * k / 3))
                key = (round(p[0], 9), round(p[1], 9))
                if key not in index:
                    index[key] = len(x)
                    x.append(p)
                ids.append(index[key])
            cells.append(ids)
            centres.append((cx, cy))
    patch = Patch(np.array(x), cells, np.zeros(len(cells), np.int8), np.array(centres))
    active = [patch.cell_at(p) for p in ((0, -SQ3 / 2), (0, SQ3 / 2), (-1.5, 0), (1.5, 0))]
    patch.cell_type[active] = CellType.ACTIVE
    _, ec = patch.edges()
    for c0, c1 in ec:
        for u, v in ((c0, c1), (c1, c0)):
            if u in active and v >= 0 and v not in active:
                patch.cell_type[v] = CellType.BUFFER
    return patch


def central_cells(patch):
    """(a, b, c, d): the lower and upper cells of the central junction, then left, right."""
    return tuple(patch.cell_at(p) for p in ((0, -SQ3 / 2), (0, SQ3 / 2), (-1.5, 0), (1.5, 0)))


def events(records):
    """An ``EVENT_DTYPE`` array from (t, kind, cells) tuples (step = round(100 t))."""
    out = np.zeros(len(records), EVENT_DTYPE)
    for i, (t, kind, cells) in enumerate(records):
        out[i]["step"] = int(round(100 * t))
        out[i]["t"] = t
        out[i]["kind"] = kind
        out[i]["cells"] = cells
        for name in ("angle_junction_lost", "angle_junction_new", "angle_link_lost",
                     "angle_link_new"):
            out[i][name] = np.nan
    return out



class FakeTrajectory(list):
    """A list of frames with the ``events`` and ``config`` a Trajectory would carry."""

    def __init__(self, frames, events=None, config=None):
        super().__init__(frames)
        self.events = events
        self.config = config or {}


def write_trajectory(path, frames, event_records, config):
    """Write frames and events to an HDF5 trajectory with the real Recorder.

    ``event_records`` are EVENT_DTYPE records; each is logged before the first frame whose
    time is ≥ its time (as the simulation would).
    """
    from t1taichi.events import EventLog
    from t1taichi.io import Recorder

    class _Sim:
        def __init__(self):
            self.i, self.events = 0, EventLog()

        def snapshot(self):
            return frames[self.i]

        def config_dict(self):
            return config

        @property
        def step(self):
            return frames[self.i]["step"]

    sim = _Sim()
    pending = list(event_records)

    def log_until(t):
        while pending and pending[0]["t"] <= t:
            r = pending.pop(0)
            sim.events.append(**{k: r[k] for k in r.dtype.names})

    with Recorder(path, every=100) as rec:
        log_until(frames[0]["t"])
        rec.start(sim)
        for i in range(1, len(frames)):
            sim.i = i
            log_until(frames[i]["t"])
            rec(sim)
