"""A T1 pass's patch into the device state, in one kernel launch.

The host pass (:class:`t1taichi.t1pass.T1Pass`) edits the host mirror and returns a
:class:`~t1taichi.t1pass.Patch`: the vertex, junction and cell rows it changed.
:func:`upload_patch` writes those rows, the four-fold table and the live counts into the
:class:`~t1taichi.engine.state.DeviceState` (the simulation's
:class:`~t1taichi.engine.device.DeviceTissue` calls it).
"""

import numpy as np
import taichi as ti

from t1taichi.engine.state import MARK_SHIFT, N_C, N_E, N_FF, N_PARK, N_V

__all__ = ["upload_patch"]


# The patch of one T1 pass goes to the device in one kernel launch (each launch, and each
# ndarray argument, costs far more than the copy of a few rows): every dirty row and the
# four-fold table, packed into one int64 and one float64 array.
#
# ints: header (_HEADER values), then per dirty vertex _VROW values (index, 4 outgoing
#       half-edges, degree, boundary flag, pull), per dirty junction _EROW (index, origins
#       and left cells of its 2 half-edges), per dirty cell 2 + max_sides (index, number of
#       sides, half-edges), per four-fold record _FROW (vertex, 2 cells, step of birth);
# reals: per dirty vertex x (2), per dirty junction l0 and its 2 myosin values, per record
#       its 2 stored myosin values and l0.
(_H_NV, _H_NE, _H_NC, _H_NFF, _H_LIVE_V, _H_LIVE_E, _H_LIVE_C, _H_STEP, _HEADER) = range(9)
_VROW, _EROW, _FROW = 8, 5, 4


@ti.kernel
def _apply_patch(s: ti.template(), ints: ti.types.ndarray(), reals: ti.types.ndarray()):
    """Write a packed patch (layout above) into the device state."""
    nv = ti.cast(ints[_H_NV], ti.i32)
    ne = ti.cast(ints[_H_NE], ti.i32)
    nc = ti.cast(ints[_H_NC], ti.i32)
    nk = ti.cast(ints[_H_NFF], ti.i32)
    step = ints[_H_STEP]
    iv = _HEADER
    ie = iv + _VROW * nv
    ic = ie + _EROW * ne
    ik = ic + (2 + s.maxs) * nc
    re = 2 * nv
    rk = re + 3 * ne
    ti.loop_config(serialize=s.serial_copies)
    for i in range(nv):
        r = iv + _VROW * i
        v = ti.cast(ints[r], ti.i32)
        s.x[v] = ti.Vector([reals[2 * i], reals[2 * i + 1]])
        for j in ti.static(range(4)):
            s.v_out[v, j] = ti.cast(ints[r + 1 + j], ti.i32)
        s.v_deg[v] = ti.cast(ints[r + 5], ti.i32)
        s.v_bnd[v] = ti.cast(ints[r + 6], ti.i32)
        s.v_pull[v] = ti.cast(ints[r + 7], ti.i32)
        s.v_touched[v] = step
        s.v_short[v] = -1  # a mark of this step's first attempt may belong to another vertex
    ti.loop_config(serialize=s.serial_copies)
    for i in range(ne):
        r = ie + _EROW * i
        e = ti.cast(ints[r], ti.i32)
        for j in ti.static(range(2)):
            s.he_org[2 * e + j] = ti.cast(ints[r + 1 + j], ti.i32)
            s.he_face[2 * e + j] = ti.cast(ints[r + 3 + j], ti.i32)
            s.myo[2 * e + j] = reals[re + 3 * i + 1 + j]
        s.l0[e] = reals[re + 3 * i]
        s.e_park[e] = -1  # a row the host writes is live (it writes no parked junction's)
        s.park_cand[e] = -1
    ti.loop_config(serialize=s.serial_copies)
    for i in range(nc):
        r = ic + (2 + s.maxs) * i
        c = ti.cast(ints[r], ti.i32)
        s.c_ns[c] = ti.cast(ints[r + 1], ti.i32)
        for j in range(s.maxs):
            s.c_he[c, j] = ti.cast(ints[r + 2 + j], ti.i32)
    ti.loop_config(serialize=s.serial_copies)
    for i in range(s.ffcap):
        s.ff_pair[i] = -1  # decisions belong to the records they were made for
    ti.loop_config(serialize=s.serial_copies)
    for i in range(nk):
        r = ik + _FROW * i
        s.ff_v[i] = ti.cast(ints[r], ti.i32)
        for j in ti.static(range(2)):
            s.ff_cells[i, j] = ti.cast(ints[r + 1 + j], ti.i32)
            s.ff_myo[i, j] = reals[rk + 3 * i + j]
        s.ff_l0[i] = reals[rk + 3 * i + 2]
        s.ff_born[i] = ints[r + 3]
    # junctions the pass removed are not parked; the others parked stay parked (the host
    # materialises any that a pass would touch: Simulation._topology_pass)
    live_e = ti.cast(ints[_H_LIVE_E], ti.i32)
    ti.loop_config(serialize=s.serial_copies)
    for e in range(live_e, ti.max(s.ctrl[N_E], live_e)):
        s.e_park[e] = -1
        s.park_cand[e] = -1
    s.ctrl[N_PARK] = 0
    ti.loop_config(serialize=s.serial_copies)
    for b in range(s.blk_parked.shape[0]):
        s.blk_parked[b] = 0
    ti.loop_config(serialize=s.serial_copies)
    for e in range(live_e):
        if s.e_park[e] >= 0:
            ti.atomic_add(s.ctrl[N_PARK], 1)
            ti.atomic_add(s.blk_parked[e >> MARK_SHIFT], 1)
    s.ctrl[N_V] = ti.cast(ints[_H_LIVE_V], ti.i32)
    s.ctrl[N_E] = ti.cast(ints[_H_LIVE_E], ti.i32)
    s.ctrl[N_C] = ti.cast(ints[_H_LIVE_C], ti.i32)
    s.ctrl[N_FF] = nk


def upload_patch(state, tissue, records, step: int, patch=None) -> None:
    """Write the rows of ``patch`` (none: only the four-fold records and the live counts),
    taken from the host mirror ``tissue``, into the device state: one packed kernel launch
    (:func:`_apply_patch`).  ``step`` marks the vertices as touched in that step."""
    s, t, rec = state, tissue, records
    none = np.zeros(0, np.int64)
    verts, edges, cells = (none,) * 3 if patch is None else (patch.vertices, patch.edges,
                                                             patch.cells)
    nv, ne, nc, nk = len(verts), len(edges), len(cells), len(rec)
    if nk > s.ffcap:
        raise RuntimeError("four-fold capacity exceeded")  # the caller reallocates first
    sizes = ((nv, _VROW, 2), (ne, _EROW, 3), (nc, 2 + s.maxs, 0), (nk, _FROW, 3))
    ints = np.empty(_HEADER + sum(n * w for n, w, _ in sizes), np.int64)
    reals = np.empty(sum(n * w for n, _, w in sizes), np.float64)
    ints[:_HEADER] = (nv, ne, nc, nk, t.n_vertices, t.n_edges, t.n_cells, step)
    # consecutive (rows, width) views of the two arrays, one pair per section
    views, at_i, at_r = [], _HEADER, 0
    for n, wi, wr in sizes:
        views.append((ints[at_i: at_i + n * wi].reshape(n, wi),
                      reals[at_r: at_r + n * wr].reshape(n, wr)))
        at_i, at_r = at_i + n * wi, at_r + n * wr
    (vi, vr), (ei, er), (ci, _), (ki, kr) = views
    if nv:
        out = t.vertex_outgoing_rows(verts)
        vi[:, 0] = verts
        vi[:, 1:5] = out
        vi[:, 5] = (out >= 0).sum(axis=1)
        vi[:, 6] = ((out >= 0) & (t.he_face[np.maximum(out, 0)] < 0)).any(axis=1)
        vi[:, 7] = t.vertex_pull[verts]
        vr[:] = t.x[verts]
    if ne:
        he = 2 * edges[:, None] + np.arange(2)
        ei[:, 0] = edges
        ei[:, 1:3] = t.he_origin[he]
        ei[:, 3:5] = t.he_face[he]
        er[:, 0] = t.l0[edges]
        er[:, 1:] = t.myosin[he]
    if nc:
        rows = t.cell_hedges_rows(cells, s.maxs)
        ci[:, 0] = cells
        ci[:, 1] = (rows >= 0).sum(axis=1)
        ci[:, 2:] = rows
    if nk:
        ki[:] = [(r.vertex, *r.cells, r.born) for r in rec]
        kr[:] = [(*r.myosin, r.l0) for r in rec]
    _apply_patch(s, ints, reals)
