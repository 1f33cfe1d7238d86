"""The T1 pass: device flags → mesh primitives on the host → patch upload (SPEC §3).

The kernels raise a flag when a junction is shorter than l_T1 and may collapse, or when a
four-fold vertex has become unstable (they also store the chosen pairing and the split
direction F̂).  Only then does the host enter: the simulation reads the state back,
:meth:`T1Pass.apply` performs the collapses (or, in a pass without collapses, the
splits) on the numpy mirror and returns a :class:`Patch`, which the simulation uploads
(:func:`t1taichi.engine.patch.upload_patch`), and the step is redone on the new topology.
Steps without topology change never enter Python.

A host entry costs two kernel launches besides the restarted step kernel: one copies x, l0
and myosin into the host mirror and brings back the junctions due for collapse and the
four-fold decisions (``DeviceState.read_for_pass``), one uploads every changed row and the
four-fold table (:mod:`t1taichi.engine.patch`).  On a CPU their loops run serially below
10^5 vertices, where launches and thread-pool wake-ups, not the copies, are what cost; the
surgery itself works on the few rows around each change (:mod:`t1taichi.mesh.topology`).

Rules (SPEC §3): a collapsing junction's myosin (by cell) and l0 are stored with the four-fold
vertex; a backward split (the two cells that lost their contact become neighbours again)
restores them; a forward split (a real T1) gives the new junction l0 = its length and m0 on
both sides, each of the two cells that gain it takes min(m, m0/2) (never below zero) from
each of its two junctions next to the new one, and each of the two cells that lost the
junction adds half its stored myosin to each of its two junctions at the vertex.  At most one
topology change per vertex per step (the reference rule lets a collapse split in its own
step); no degree > 4.  Which short junctions collapse, on the boundary too, and what happens
to the others: :mod:`t1taichi.mesh.rules`.
"""


import math
from dataclasses import dataclass

import numpy as np

from t1taichi.engine.state import HALT_COLLAPSE, HALT_SPLIT
from t1taichi.events import BACKWARD, COLLAPSE, FORWARD
from t1taichi.mesh.rules import COLLAPSE as COLLAPSE_ACTION
from t1taichi.mesh.rules import (
    FOLDS,
    MIDPOINT,
    merge_position,
    merge_vertex,
)

__all__ = ["T1Pass", "FourFold", "Patch"]


@dataclass
class FourFold:
    """A four-fold vertex and what its collapsed junction left behind."""

    vertex: int
    cells: tuple          # (int, int): the two cells the collapsed junction separated
    myosin: tuple         # (float, float): their myosin on it, in the order of ``cells``
    l0: float
    born: int                    # the step of the collapse
    angle: float                 # orientation of the collapsed junction (rad, [0, π))


def _orientation(d) -> float:
    return float(math.atan2(d[1], d[0]) % math.pi)


@dataclass(frozen=True)
class Patch:
    """What one T1 pass changed in the host mirror: the rows to upload and the events.

    The simulation applies it: it appends the events to its log and uploads the rows with
    :func:`t1taichi.engine.patch.upload_patch`, or, when :meth:`fits` is false, reallocates
    the device state.
    """

    vertices: np.ndarray          # (n,) int64 vertex rows to upload
    edges: np.ndarray             # junction rows
    cells: np.ndarray             # cell rows
    events: list                  # keyword dicts of :meth:`t1taichi.events.EventLog.append`
    max_sides: int                # the most sides of a cell it changed (0: none changed)
    n_records: int                # four-fold records now
    counts: tuple[int, int, int]  # vertices, junctions and cells now

    def fits(self, state) -> bool:
        """Whether the device state has the capacity for the mesh after this pass."""
        nv, ne, nc = self.counts
        return (self.max_sides <= state.maxs and self.n_records <= state.ffcap
                and nv <= state.vcap and ne <= state.ecap and nc <= state.ccap)


class T1Pass:
    """Host side of T1 transitions: the four-fold records and the surgery of a pass.

    It works on the host mirror of the mesh it is handed and on what the device brought
    back; it holds no simulation and touches no device state.

    Parameters
    ----------
    params : ModelParams
        l_T1, split_factor, m0, t1_rule.
    enabled : bool
        False makes T1s impossible (``RunOptions(topology=False)``), e.g. for benchmarks.
    validate : bool
        ``Tissue.validate()`` after every pass (``RunOptions(validate_topology=True)``).

    Attributes
    ----------
    records : list of FourFold
        The four-fold vertices now in the tissue.
    host_entries : int
        Passes performed.
    """

    def __init__(self, params, enabled: bool = True, validate: bool = False):
        self.params = params
        self.enabled = bool(enabled)
        self.validate = bool(validate)
        self.records: list[FourFold] = []
        self.host_entries = 0

    def snapshot_records(self) -> dict:
        """The four-fold records as frame arrays (``ff_*`` keys of docs/FORMAT.md)."""
        rec = self.records
        return {
            "ff_vertex": np.array([r.vertex for r in rec], np.int32),
            "ff_cells": np.array([r.cells for r in rec], np.int32).reshape(-1, 2),
            "ff_myosin": np.array([r.myosin for r in rec], np.float64).reshape(-1, 2),
            "ff_l0": np.array([r.l0 for r in rec], np.float64),
            "ff_born": np.array([r.born for r in rec], np.int64),
            "ff_angle": np.array([r.angle for r in rec], np.float64),
        }

    def load_records(self, frame: dict) -> None:
        """Restore the four-fold records from a frame (resume)."""
        n = len(frame.get("ff_vertex", ()))
        born = frame.get("ff_born", np.full(n, -1))
        angle = frame.get("ff_angle", np.full(n, np.nan))
        self.records = [
            FourFold(int(frame["ff_vertex"][i]), tuple(int(c) for c in frame["ff_cells"][i]),
                     tuple(float(m) for m in frame["ff_myosin"][i]), float(frame["ff_l0"][i]),
                     int(born[i]), float(angle[i]))
            for i in range(n)]

    # --- the pass ---------------------------------------------------------------------------
    def materialize(self, tissue, parked: np.ndarray, x_merged: np.ndarray) -> Patch:
        """Perform on ``tissue`` the collapses the device made itself
        (:mod:`t1taichi.engine.flicker`), whose four-fold vertices are still there.

        Parameters
        ----------
        tissue : Tissue
            The host mirror: the topology from before those collapses, x, l0 and myosin from
            the device (the parked junctions' l0 and myosin are the stored values).
        parked : (n,) structured
            ``junction``, ``step`` (of the collapse), ``angle`` (the junction's orientation
            before it), by junction (:meth:`~t1taichi.engine.state.DeviceState.read_parked`).
        x_merged : (n, 2)
            The four-fold vertices' positions now (the device moved them since).

        Returns
        -------
        Patch
            No events: the device logged the collapses.
        """
        from t1taichi.mesh import collapse_edge

        self.host_entries += 1
        tissue.clear_dirty()
        held = _Held(parked["junction"], self.records)
        for cand, born, angle, xm in zip(parked["junction"], parked["step"], parked["angle"],
                                         x_merged, strict=True):
            e = held.edge[int(cand)]
            res = collapse_edge(tissue, e)
            tissue.x[res.vertex] = xm
            held.collapsed(e, res)
            c0, c1 = res.cells_lost
            mc = res.myosin_by_cell
            self.records.append(FourFold(res.vertex, (c0, c1), (mc[c0], mc[c1]), res.l0,
                                         int(born), float(angle)))
            held.add(self.records[-1])
        return self._patch(tissue, [])

    def parked_in_the_way(self, tissue, parked: np.ndarray, dyn: dict,
                          halt: int) -> np.ndarray:
        """Which of the junctions the device holds collapsed must be performed on the host
        before the pass that ``halt`` asks for: those whose four-fold test chose the forward
        pairing, and any whose rows the pass could write.  The host mirror does not know of
        the others, which stay collapsed on the device.

        A pass writes the rows of the vertices it changes and of their neighbours, of the
        cells around them, and of the vertices and junctions its collapses renumber (the
        last slots move into the removed ones).  A parked junction is in the way when an end
        lies within two junctions of any of those vertices, one of its cells is around one,
        or it, an end or an arm lies among the slots that may move.  Conservative: it may
        take more than needed, never fewer.

        Parameters
        ----------
        tissue : Tissue
            The host mirror (without the parked collapses).
        parked : (n,) structured
            :meth:`~t1taichi.engine.state.DeviceState.read_parked`.
        dyn : dict
            What the device brought back (as :meth:`apply` takes it).
        halt : int
            The device's halt bits.

        Returns
        -------
        (n,) bool
        """
        from t1taichi.engine.flicker import FORWARD_DUE

        t = tissue
        j = parked["junction"]
        a, b = t.he_origin[2 * j], t.he_origin[2 * j + 1]
        left, right = t.he_face[2 * j], t.he_face[2 * j + 1]
        arms = t.vertex_outgoing_rows(np.concatenate([a, b]))
        arm_edge = np.where(arms >= 0, arms >> 1, -1).reshape(2, len(j), -1)
        arm_edge = np.maximum(arm_edge[0].max(axis=1), arm_edge[1].max(axis=1))
        sites = []
        removals = 0
        if halt & HALT_COLLAPSE:
            d = np.setdiff1d(dyn["due"], j)
            sites += [t.he_origin[2 * d], t.he_origin[2 * d + 1]]
            removals = len(d)
        elif halt & HALT_SPLIT:
            k = dyn["ff_pair"]
            sites.append(np.array([r.vertex for r, kk in zip(self.records, k, strict=True)
                                   if kk >= 0], np.int64))
        need = parked["pair"] == FORWARD_DUE
        while True:
            m = removals + int(need.sum())
            nv, ne = t.n_vertices - m, t.n_edges - m  # slots from here on may move
            tail_e = np.arange(max(ne, 0), t.n_edges)
            ring1 = _ring(t, np.concatenate(sites + [a[need], b[need],
                                                     np.arange(max(nv, 0), t.n_vertices),
                                                     t.he_origin[2 * tail_e],
                                                     t.he_origin[2 * tail_e + 1]]))
            cells = np.union1d(t.he_face[_outgoing(t, ring1)],
                               t.he_face[np.concatenate([2 * tail_e, 2 * tail_e + 1])])
            ring2 = _ring(t, ring1)
            hit = (np.isin(a, ring2) | np.isin(b, ring2) | np.isin(left, cells)
                   | np.isin(right, cells) | (a >= nv) | (b >= nv) | (j >= ne)
                   | (arm_edge >= ne))
            if not np.any(hit & ~need):
                return need
            need = need | hit

    def _patch(self, tissue, events: list) -> Patch:
        if self.validate:
            tissue.validate()
        # indices touched by an earlier change of this pass may now lie past the end (their
        # element moved into a removed slot and is marked there)
        rows = (np.array(sorted(v for v in tissue.dirty_vertices if v < tissue.n_vertices),
                         np.int64),
                np.array(sorted(e for e in tissue.dirty_edges if e < tissue.n_edges), np.int64),
                np.array(sorted(tissue.dirty_cells), np.int64))
        tissue.clear_dirty()
        # only the cells it changed can have outgrown the device's rows
        sides = max((len(tissue.face_cycle(tissue.cell_he[c])) for c in rows[2]), default=0)
        return Patch(*rows, events=events, max_sides=sides,
                     n_records=len(self.records),
                     counts=(tissue.n_vertices, tissue.n_edges, tissue.n_cells))

    def apply(self, tissue, dyn: dict, halt: int, step: int, t: float) -> Patch:
        """Perform on ``tissue`` the topology changes the device flagged at ``step``.

        Parameters
        ----------
        tissue : Tissue
            The host mirror, with the device's x, l0 and myosin of this step.
        dyn : dict
            What the device brought back (:meth:`~t1taichi.engine.state.DeviceState.
            read_for_pass`): with collapses, the junctions ``due`` (n,), their
            ``due_length`` (n,) and ``keep`` (n,), the end a collapse keeps (of a pinched
            corner's side; −1 elsewhere); the four-fold decisions ``ff_pair`` (K,),
            ``ff_dir`` (K, 2);
            ``parked``: the junctions the device holds collapsed (none of which is in the way
            of this pass: :meth:`parked_in_the_way`), if any.
        halt : int
            The device's halt bits: collapses are done first; splits in a pass without any.
        step, t : int, float
            The clock, for the records and the events.

        Returns
        -------
        Patch
        """
        self.host_entries += 1
        tissue.clear_dirty()
        events: list[dict] = []
        changed = 0
        if halt & HALT_COLLAPSE:
            changed = self._collapses(tissue, dyn["due"], dyn["due_length"], dyn["keep"],
                                      dyn.get("parked"), step, t, events)
        elif halt & HALT_SPLIT:
            changed = self._splits(tissue, dyn["ff_pair"], dyn["ff_dir"], step, t, events)
        if changed == 0:
            raise RuntimeError(
                f"internal error at step {step}: the device flagged a topology change "
                f"(halt bits {halt}) that the host found nothing to do for")
        return self._patch(tissue, events)

    def _collapsible(self, t, e: int, touched: set) -> bool:
        """Whether junction e collapses now (:mod:`t1taichi.mesh.rules`): neither end was
        touched in this pass, and the rule allows it (found locally)."""
        from t1taichi.mesh.topology import collapse_action

        a, b = t.he_origin[2 * e], t.he_origin[2 * e + 1]
        if a in touched or b in touched:
            return False
        return collapse_action(t, e) == COLLAPSE_ACTION

    def _collapses(self, t, due: np.ndarray, lengths: np.ndarray, keep: np.ndarray, parked,
                   step: int, time: float, events: list) -> int:
        """Collapse the short junctions that may collapse, shortest first.

        ``due`` (n,): the junctions the device flags (shorter than l_T1 in its precision,
        or the side of a pinched corner of a cell or of the outline,
        :func:`t1taichi.mesh.rules.pinched_corners`, ``pinched_outline``); ``lengths``
        (n,) their lengths; ``keep`` (n,) the end whose position a collapse of a pinched
        corner's side keeps, −1 for the others; ``parked``: the junctions the device holds
        collapsed (not candidates here), or None.  The merged vertex goes where it folds
        nothing (:func:`t1taichi.mesh.rules.merge_vertex`), or, where every place folds, to
        the usual one."""
        from t1taichi.mesh import collapse_edge

        due, lengths, keep = (np.asarray(a) for a in (due, lengths, keep))
        if parked is not None:
            live = ~np.isin(due, parked)  # collapsed on the device already
            due, lengths, keep = due[live], lengths[live], keep[live]
        # pinched-corner side -> which end (0: he_origin[2e], 1: the other) to keep
        side = {int(e): int(k != t.he_origin[2 * e])
                for e, k in zip(due[keep >= 0], keep[keep >= 0], strict=True)}
        order = due[np.lexsort((due, lengths))]
        touched: set[int] = set()
        held = _Held(order, self.records)  # candidate -> its current index
        done = 0
        for cand in order:
            e = held.edge[int(cand)]
            if e < 0:
                continue
            if not self._collapsible(t, e, touched):
                continue
            keep_end = int(t.he_origin[2 * e + side[int(cand)]]) if int(cand) in side else -1
            where = merge_vertex(t, e, keep_end, unfold=self.params.min_corner > 0)
            if where == FOLDS:  # every place folds: the usual one (waiting folds it anyway)
                where = keep_end if keep_end >= 0 else MIDPOINT
            d = t.x[t.he_origin[2 * e + 1]] - t.x[t.he_origin[2 * e]]
            x_merged = merge_position(t, e, where)
            res = collapse_edge(t, e)
            t.x[res.vertex] = x_merged
            done += 1
            held.collapsed(e, res)
            for old, new in res.moved_vertex.items():
                if old in touched:
                    touched.discard(old)
                    touched.add(new)
            touched.add(res.vertex)
            c0, c1 = res.cells_lost
            mc = res.myosin_by_cell
            if res.degree == 4:  # a merge at a boundary corner leaves nothing to resolve
                self.records.append(FourFold(res.vertex, (c0, c1), (mc[c0], mc[c1]), res.l0,
                                             step, _orientation(d)))
                held.add(self.records[-1])
            events.append(dict(step=step, t=time, kind=COLLAPSE, vertex=res.vertex,
                               cells=(c0, c1) + tuple(res.cells_end),
                               angle_junction_lost=_orientation(d), angle_link_lost=np.nan))
        return done

    def _splits(self, t, k_all: np.ndarray, dirs: np.ndarray, step: int, time: float,
                events: list) -> int:
        """Split the four-fold vertices the device found unstable: record i with pairing
        ``k_all[i]`` (−1: it stays) along ``dirs[i]`` (K, 2)."""
        from t1taichi.mesh import pairing_cells, split_vertex

        p = self.params
        m0 = p.m0
        length = p.split_factor * p.l_T1
        done = 0
        keep = []
        touched: set[int] = set()
        for i, rec in enumerate(self.records):
            k = int(k_all[i])
            if k < 0 or rec.vertex in touched:
                keep.append(rec)
                continue
            gain, lose = pairing_cells(t, rec.vertex, k)
            gain = (int(gain[0]), int(gain[1]))
            backward = set(gain) == set(rec.cells)
            if backward:
                by_cell = dict(zip(rec.cells, rec.myosin, strict=True))
                l0_back = 0.0 if p.t1_rule == "reference" else rec.l0
                res = split_vertex(t, rec.vertex, k, dirs[i], length, l0_back, by_cell)
            else:
                res = split_vertex(t, rec.vertex, k, dirs[i], length, length,
                                   {gain[0]: m0, gain[1]: m0})
                _redistribute(t, res, rec, m0)
            done += 1
            touched.update((res.vertex_a, res.vertex_b))
            pa, pb = t.x[res.vertex_a], t.x[res.vertex_b]
            new_angle = _orientation(pa - pb)
            if backward:
                events.append(dict(step=step, t=time, kind=BACKWARD, vertex=rec.vertex,
                                   cells=tuple(rec.cells) + tuple(int(c) for c in lose),
                                   angle_junction_lost=np.nan, angle_junction_new=new_angle))
            else:
                c0, c1 = rec.cells
                cen = {c: _centroid(t, c) if c >= 0 else np.full(2, np.nan)
                       for c in (c0, c1) + gain}
                events.append(dict(
                    step=step, t=time, kind=FORWARD, vertex=rec.vertex,
                    cells=(c0, c1) + gain, angle_junction_lost=rec.angle,
                    angle_junction_new=new_angle,
                    angle_link_lost=_orientation(cen[c1] - cen[c0]),
                    angle_link_new=_orientation(cen[gain[1]] - cen[gain[0]])))
        self.records = keep
        return done


class _Held:
    """Indices held across the collapses of one pass, kept valid through the collapses'
    swap-removals (:class:`~t1taichi.mesh.topology.CollapseResult` ``moved_edge``,
    ``moved_vertex``): the candidate junctions' current indices (``edge``, −1 once
    collapsed) and the four-fold records' vertices.  Each collapse costs a few dictionary
    lookups, not a scan of all that is held."""

    def __init__(self, edges, records):
        self.edge = {int(e): int(e) for e in edges}
        self._key = dict(self.edge)  # current index -> candidate
        self._record = {r.vertex: r for r in records}

    def add(self, record: FourFold) -> None:
        self._record[record.vertex] = record

    def collapsed(self, e: int, res) -> None:
        """Junction e collapsed with result ``res``."""
        key = self._key.pop(e, None)
        if key is not None:
            self.edge[key] = -1
        for old, new in res.moved_edge.items():
            key = self._key.pop(old, None)
            if key is not None:
                self.edge[key] = new
                self._key[new] = key
        for old, new in res.moved_vertex.items():
            rec = self._record.pop(old, None)
            if rec is not None:
                rec.vertex = new
                self._record[new] = rec


def _outgoing(t, verts) -> np.ndarray:
    """The outgoing half-edges of some vertices, flat."""
    rows = t.vertex_outgoing_rows(np.asarray(verts, np.int64))
    return rows[rows >= 0]


def _ring(t, verts) -> np.ndarray:
    """Some vertices and their neighbours (unique)."""
    verts = np.unique(np.asarray(verts, np.int64))
    return np.union1d(verts, t.he_origin[_outgoing(t, verts) ^ 1])


def _redistribute(t, res, rec: FourFold, m0: float) -> None:
    """Myosin after a forward split (SPEC §3.3)."""
    e = res.edge
    for h in (2 * e, 2 * e + 1):
        if t.he_face[h] < 0:
            continue  # the outside carries no myosin
        for nb in (t.he_next[h], _prev(t, h)):
            take = min(max(t.myosin[nb], 0.0), m0 / 2)
            t.myosin[nb] -= take
    for c, m in zip(rec.cells, rec.myosin, strict=True):
        if c < 0:
            continue
        h_out = _outgoing_in_cell(t, (res.vertex_a, res.vertex_b), c)
        t.myosin[h_out] += m / 2
        t.myosin[_prev(t, h_out)] += m / 2


def _centroid(t, c: int) -> np.ndarray:
    """Polygon centroid of one cell, summed along its own cycle (independent of how
    junctions are numbered)."""
    from t1taichi.frame import cell_centroids

    verts = t.he_origin[t.face_cycle(t.cell_he[c])]
    return cell_centroids(t.x, [0, len(verts)], verts)[0]


def _prev(t, h: int) -> int:
    """The half-edge before h in its face cycle."""
    return t.face_cycle(h)[-1]


def _outgoing_in_cell(t, vertices, cell: int) -> int:
    """The half-edge of ``cell`` leaving one of ``vertices`` (the first of them it touches;
    a cell passes a vertex once), found along the cell's cycle."""
    leaving = {int(t.he_origin[h]): h for h in t.face_cycle(t.cell_he[cell])}
    for v in vertices:
        if v in leaving:
            return leaving[v]
    raise RuntimeError(f"cell {cell} does not touch vertices {vertices}")

