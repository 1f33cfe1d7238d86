"""The T1 pass: device flags → mesh primitives on the host → patch upload (SPEC §3).

The kernels raise a flag when an interior junction is shorter than l_T1 and may collapse, or
when a four-fold vertex has become unstable (they also store the chosen pairing and the split
direction F̂).  Only then does the host enter: it reads the state, performs the collapses (or,
in a pass without collapses, the splits) on its numpy mirror, uploads the changed rows, and
the step is redone on the new topology.  Steps without topology change never enter Python.

Rules (SPEC §3): a collapsing junction's myosin (by cell) and l0 are stored with the four-fold
vertex; a backward split (the two cells that lost their contact become neighbours again)
restores them; a forward split (a real T1) gives the new junction l0 = its length and m0 on
both sides, each of the two cells that gain it takes min(m, m0/2) (never below zero) from
each of its two junctions next to the new one, and each of the two cells that lost the
junction adds half its stored myosin to each of its two junctions at the vertex.  At most one
topology change per vertex per step; boundary vertices never split; no degree > 4.
"""


import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from t1taichi.engine.state import N_FF
from t1taichi.events import BACKWARD, COLLAPSE, FORWARD

__all__ = ["TopologyPass", "FourFold"]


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


@ti.kernel
def _patch_vertices(s: ti.template(), idx: ti.types.ndarray(), x: ti.types.ndarray(),
                    out: ti.types.ndarray(), deg: ti.types.ndarray(),
                    bnd: ti.types.ndarray(), pull: ti.types.ndarray(), step: ti.i64):
    for i in range(idx.shape[0]):
        v = idx[i]
        s.x[v] = ti.Vector([x[i, 0], x[i, 1]])
        for j in ti.static(range(4)):
            s.v_out[v, j] = out[i, j]
        s.v_deg[v] = deg[i]
        s.v_bnd[v] = bnd[i]
        s.v_pull[v] = pull[i]
        s.v_touched[v] = step


@ti.kernel
def _patch_edges(s: ti.template(), idx: ti.types.ndarray(), org: ti.types.ndarray(),
                 face: ti.types.ndarray(), l0: ti.types.ndarray(), myo: ti.types.ndarray()):
    for i in range(idx.shape[0]):
        e = idx[i]
        for j in ti.static(range(2)):
            s.he_org[2 * e + j] = org[i, j]
            s.he_face[2 * e + j] = face[i, j]
            s.myo[2 * e + j] = myo[i, j]
        s.l0[e] = l0[i]


@ti.kernel
def _load_fourfold(s: ti.template(), v: ti.types.ndarray(), cells: ti.types.ndarray(),
                   myo: ti.types.ndarray(), l0: ti.types.ndarray(), born: ti.types.ndarray()):
    for i in range(s.ffcap):
        s.ff_pair[i] = -1  # decisions belong to the records they were made for
    for i in range(v.shape[0]):
        s.ff_v[i] = v[i]
        for j in ti.static(range(2)):
            s.ff_cells[i, j] = cells[i, j]
            s.ff_myo[i, j] = myo[i, j]
        s.ff_l0[i] = l0[i]
        s.ff_born[i] = born[i]
    s.ctrl[N_FF] = v.shape[0]


@ti.kernel
def _patch_cells(s: ti.template(), idx: ti.types.ndarray(), hes: ti.types.ndarray(),
                 ns: ti.types.ndarray()):
    for i in range(idx.shape[0]):
        c = idx[i]
        for j in range(hes.shape[1]):
            s.c_he[c, j] = hes[i, j]
        s.c_ns[c] = ns[i]


class TopologyPass:
    """Host side of T1 transitions for one :class:`~t1taichi.simulation.Simulation`.

    Attributes
    ----------
    enabled : bool
        False makes T1s impossible (``RunOptions(topology=False)``), e.g. for benchmarks.
    records : list of FourFold
        The four-fold vertices now in the tissue.
    """

    def __init__(self, sim):
        self.sim = sim
        self.enabled = bool(getattr(sim.options, "topology", True))
        self.records: list[FourFold] = []
        self.host_entries = 0

    # --- device mirror of the four-fold records -------------------------------------------
    def upload_fourfold(self) -> None:
        """Write the four-fold records into the device fields (one kernel launch)."""
        s = self.sim.state
        rec = self.records
        if len(rec) > s.ffcap:
            raise RuntimeError("four-fold capacity exceeded")  # _upload_changes grows first
        _load_fourfold(s, np.array([r.vertex for r in rec], np.int32),
                       np.array([r.cells for r in rec], np.int32).reshape(-1, 2),
                       np.array([r.myosin for r in rec], np.float64).reshape(-1, 2),
                       np.array([r.l0 for r in rec], np.float64),
                       np.array([r.born for r in rec], np.int64))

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

    def warm_up(self) -> None:
        """Compile the patch kernels now (with empty patches) rather than at the first T1."""
        s, z = self.sim.state, np.zeros(0, np.int32)
        _patch_vertices(s, z, np.zeros((0, 2)), np.zeros((0, 4), np.int32), z, z, z,
                        self.sim.step)
        _patch_edges(s, z, np.zeros((0, 2), np.int32), np.zeros((0, 2), np.int32),
                     np.zeros(0), np.zeros((0, 2)))
        _patch_cells(s, z, np.zeros((0, s.maxs), np.int32), z)

    # --- the pass ---------------------------------------------------------------------------
    def apply(self, halt: int) -> None:
        """Perform the topology changes the device flagged at the current step."""
        from t1taichi.engine.state import HALT_COLLAPSE, HALT_SPLIT

        sim = self.sim
        self.host_entries += 1
        sim.sync_host()
        tissue = sim.tissue
        tissue.clear_dirty()
        changed = 0
        if halt & HALT_COLLAPSE:
            changed = self._collapses()
        elif halt & HALT_SPLIT:
            changed = self._splits()
        if changed == 0:
            raise RuntimeError(
                f"internal error at step {sim.step}: the device flagged a topology change "
                f"(halt bits {halt}) that the host found nothing to do for")
        if sim.options.validate_topology:
            tissue.validate()
        self._upload_changes()

    def _eligible(self, e: int, touched: set) -> bool:
        t = self.sim.tissue
        a, b = t.he_origin[2 * e], t.he_origin[2 * e + 1]
        c0, c1 = t.he_face[2 * e], t.he_face[2 * e + 1]
        if c0 < 0 or c1 < 0 or a in touched or b in touched:
            return False
        bnd = self._vbnd
        deg = self._vdeg
        ns = self._ns
        return (not bnd[a] and not bnd[b] and deg[a] == 3 and deg[b] == 3
                and ns[c0] > 3 and ns[c1] > 3)

    def _collapses(self) -> int:
        from t1taichi.mesh import collapse_edge

        sim, t = self.sim, self.sim.tissue
        lengths = sim.state.length.to_numpy()[: t.n_edges]
        short = np.flatnonzero(lengths < sim.params.l_T1)
        order = short[np.lexsort((short, lengths[short]))]
        self._vbnd = t.vertex_boundary()
        self._vdeg = t.vertex_degree()
        self._ns = t.cell_nsides()
        touched: set[int] = set()
        slot = {int(e): int(e) for e in order}  # candidate -> its current index
        done = 0
        for cand in order:
            e = slot[int(cand)]
            if e < 0 or not self._eligible(e, touched):
                continue
            d = t.x[t.he_origin[2 * e + 1]] - t.x[t.he_origin[2 * e]]
            res = collapse_edge(t, e)
            done += 1
            # keep indices held elsewhere valid after the swap-removals
            for old, new in res.moved_edge.items():
                for key, val in slot.items():
                    if val == old:
                        slot[key] = new
            slot[int(cand)] = -1
            for r in self.records:
                r.vertex = res.moved_vertex.get(r.vertex, r.vertex)
            touched = {res.moved_vertex.get(v, v) for v in touched}
            touched.add(res.vertex)
            self._vbnd = t.vertex_boundary()
            self._vdeg = t.vertex_degree()
            self._ns = t.cell_nsides()
            c0, c1 = res.cells_lost
            mc = res.myosin_by_cell
            self.records.append(FourFold(res.vertex, (c0, c1), (mc[c0], mc[c1]), res.l0,
                                         sim.step, _orientation(d)))
            sim.events.append(step=sim.step, t=sim.t, kind=COLLAPSE, vertex=res.vertex,
                              cells=(c0, c1) + tuple(res.cells_end),
                              angle_junction_lost=_orientation(d),
                              angle_link_lost=np.nan)
        return done

    def _splits(self) -> int:
        from t1taichi.mesh import pairing_cells, split_vertex

        sim, t, p = self.sim, self.sim.tissue, self.sim.params
        s = sim.state
        k_all = s.ff_pair.to_numpy()[: len(self.records)]
        dirs = s.ff_dir.to_numpy()[: len(self.records)]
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
                self._redistribute(res, rec, m0)
            done += 1
            touched.update((res.vertex_a, res.vertex_b))
            pa, pb = t.x[res.vertex_a], t.x[res.vertex_b]
            new_angle = _orientation(pa - pb)
            if backward:
                sim.events.append(step=sim.step, t=sim.t, kind=BACKWARD, vertex=rec.vertex,
                                  cells=tuple(rec.cells) + tuple(int(c) for c in lose),
                                  angle_junction_lost=np.nan, angle_junction_new=new_angle)
            else:
                c0, c1 = rec.cells
                cen = {c: _centroid(t, c) for c in (c0, c1) + gain}
                sim.events.append(
                    step=sim.step, t=sim.t, kind=FORWARD, vertex=rec.vertex,
                    cells=(c0, c1) + gain, angle_junction_lost=rec.angle,
                    angle_junction_new=new_angle,
                    angle_link_lost=_orientation(cen[c1] - cen[c0]),
                    angle_link_new=_orientation(cen[gain[1]] - cen[gain[0]]))
        self.records = keep
        return done

    def _redistribute(self, res, rec: FourFold, m0: float) -> None:
        """Myosin after a forward split (SPEC §3.3)."""
        t = self.sim.tissue
        e = res.edge
        for h in (2 * e, 2 * e + 1):
            for nb in (t.he_next[h], _prev(t, h)):
                take = min(max(t.myosin[nb], 0.0), m0 / 2)
                t.myosin[nb] -= take
        for c, m in zip(rec.cells, rec.myosin, strict=True):
            h_out = _outgoing_in_cell(t, (res.vertex_a, res.vertex_b), c)
            t.myosin[h_out] += m / 2
            t.myosin[_prev(t, h_out)] += m / 2

    def _upload_changes(self) -> None:
        sim, t = self.sim, self.sim.tissue
        s = sim.state
        from t1taichi.engine.state import N_C, N_E, N_V

        need_sides = int(t.cell_nsides().max())
        if need_sides > s.maxs or len(self.records) > s.ffcap:
            sim._allocate(max_sides=max(s.maxs, need_sides + 4),
                          ff_capacity=max(s.ffcap, 2 * len(self.records)))
        else:
            # indices touched by an earlier change of this pass may now lie past the end
            # (their element moved into a removed slot and is marked there)
            verts = np.array(sorted(v for v in t.dirty_vertices if v < t.n_vertices), np.int32)
            edges = np.array(sorted(e for e in t.dirty_edges if e < t.n_edges), np.int32)
            cells = np.array(sorted(t.dirty_cells), np.int32)
            if len(verts):
                out = t.vertex_outgoing_rows(verts)
                bnd = np.isin(verts, t.he_origin[t.he_face < 0]).astype(np.int32)
                _patch_vertices(s, verts, np.ascontiguousarray(t.x[verts]), out,
                                (out >= 0).sum(axis=1).astype(np.int32), bnd,
                                t.vertex_pull[verts].astype(np.int32), sim.step)
            if len(edges):
                he = (2 * edges[:, None] + np.arange(2)).astype(np.int64)
                _patch_edges(s, edges, t.he_origin[he].astype(np.int32),
                             t.he_face[he].astype(np.int32), t.l0[edges].astype(np.float64),
                             t.myosin[he].astype(np.float64))
            if len(cells):
                rows = t.cell_hedges_rows(cells, s.maxs)
                _patch_cells(s, cells, rows, (rows >= 0).sum(axis=1).astype(np.int32))
            s.ctrl[N_V] = t.n_vertices
            s.ctrl[N_E] = t.n_edges
            s.ctrl[N_C] = t.n_cells
            self.upload_fourfold()
        t.clear_dirty()


def _centroid(t, c: int) -> np.ndarray:
    """Polygon centroid of one cell, summed along its own cycle (independent of how
    junctions are numbered)."""
    from t1taichi.analysis.links import cell_centroids

    hs = t.cell_hedges_rows([c], int(t.he_next.size))[0]
    verts = t.he_origin[hs[hs >= 0]]
    return cell_centroids(t.x, [0, len(verts)], verts)[0]


def _prev(t, h: int) -> int:
    """The half-edge before h in its face cycle."""
    g = h
    while True:
        n = int(t.he_next[g])
        if n == h:
            return g
        g = n


def _outgoing_in_cell(t, vertices, cell: int) -> int:
    """The half-edge of ``cell`` leaving one of ``vertices``."""
    for v in vertices:
        for h in t.vertex_outgoing_rows(np.array([v]))[0]:
            if h >= 0 and t.he_face[h] == cell:
                return int(h)
    raise RuntimeError(f"cell {cell} does not touch vertices {vertices}")


def _pad1(values, n, dtype):
    out = np.zeros(n, dtype)
    out[: len(values)] = values
    return out


def _pad2(values, n, dtype):
    out = np.zeros((n, 2), dtype)
    out[: len(values)] = values
    return out
