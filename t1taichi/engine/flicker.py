"""Collapses and backward splits on the device: flicker that never leaves it (SPEC §3, §5).

A four-fold vertex that splits straight back (a backward split restores the junction it came
from, with its stored myosin and l0) changes no neighbours.  In random patches most collapses
end that way, every few steps for hundreds of t* (SPEC §5), and each used to cost two host
entries.  Here the kernels do both halves themselves, for the common case: an interior
junction between three-fold interior vertices (:mod:`t1taichi.mesh.rules` ``COLLAPSE``, away
from the boundary).

* **Collapse** (:func:`park`): the junction's slot is kept ("parked"): its l0 and myosin stay
  in place, frozen (they are what SPEC §3.1 stores); its first end ``a`` moves to the midpoint
  (for a pinched corner's side, to the side's far end; one whose merged vertex would be
  folded there goes to the host, :mod:`t1taichi.engine.merge`, and a candidate next to a
  vertex an earlier collapse of the step moved waits a step) and takes the other end's arms (its
  row becomes the four arms, CCW from the arm with the smallest cell id, exactly the row the
  host would build); the other end ``b`` keeps its row
  but has degree 0 (no force, no guard); the two cells drop the junction's half-edges from
  their rows.
* **Test** (:func:`parked_test`): the four-fold test of :func:`~t1taichi.engine.physics.
  split_decision` with the parked junction's cells, myosin and l0.  A backward decision is
  done here; a forward one (a real T1, which changes neighbours) halts for the host.
* **Backward split** (:func:`unpark`): every row is put back as it was before the collapse
  (the two half-edges go back into their cells' rows after the half-edge that ends where each
  starts), the two ends at the four-fold vertex ± l_split/2 along F̂ (the end whose arms are
  in the pairing's first group at +), l0 back to the stored value (0 with
  ``t1_rule="reference"``).  Only the cells around the two ends (``c_touched``) and their
  junctions are computed again after a collapse or a split.

So the host mirror, which never saw the collapse, is exact again after the backward split.
A host pass performs on its mirror only the parked collapses it must — one due a forward
split, and any whose rows the pass could write
(:meth:`t1taichi.t1pass.T1Pass.parked_in_the_way`) — and the others stay parked; a
snapshot performs them all (:meth:`~t1taichi.t1pass.T1Pass.materialize`).  A replay
from a batch start parks again those parked then (:func:`repark`).  Each collapse and
backward split writes an event record into the device buffer (``ev_*``), which the host
drains after every batch.

Parking and unparking run in serial loops in junction order (``ti.loop_config(serialize=
True)``), so two junctions of one cell or vertex never race and the result does not depend on
threads; a candidate that is no longer eligible when its turn comes (an earlier one of the
same step took its vertex) waits for the next step.

**Blocks.** This work touches a few junctions and cells of the mesh per step, so the
parallel engine's loops for it do not pass over the mesh: each candidate, junction due back
and touched cell also marks its block of ``MARK_BLOCK`` (64) junctions or cells
(``blk_cand``, ``blk_unpark``, ``blk_touched``; ``blk_parked`` counts a block's parked
junctions), and those loops (the ``*_block`` functions at the end of this module) visit the
marked blocks only — the serial ones (park, unpark) still in junction order.  (On a
10⁶-cell patch a pass over the junctions is ≈ 3–9 ms; the block loops' cost is that of the
few blocks marked.)  The serial engine, for small meshes, passes over the mesh instead: the
results are the same, since computing an unchanged cell or junction again gives the same
values.
"""

import taichi as ti

from t1taichi.engine import physics
from t1taichi.engine.state import (
    DEV,
    DEV_UNPARK,
    EVENT_CAPACITY,
    HALT,
    HALT_REDO,
    HALT_SPLIT,
    I_T1REF,
    MARK_BLOCK,
    MARK_SHIFT,
    N_C,
    N_E,
    N_EV,
    N_PARK,
    P_LSPLIT,
    P_LT1,
    P_TANFOLD,
)
from t1taichi.events import BACKWARD, COLLAPSE

#: ``park_pair`` of a parked junction whose four-fold test chose the forward pairing.
FORWARD_DUE = -2


@ti.func
def _orientation(d):
    """Orientation of d in [0, π)."""
    ang = ti.atan2(d[1], d[0])
    if ang < 0.0:
        ang += ti.math.pi
    if ang >= ti.math.pi:
        ang -= ti.math.pi
    return ang


@ti.func
def _emit(s: ti.template(), step: ti.i64, kind: ti.i32, v: ti.i32, c0: ti.i32, c1: ti.i32,
          c2: ti.i32, c3: ti.i32, lost, new):
    i = s.ctrl[N_EV]
    s.ctrl[N_EV] = i + 1
    s.ev_step[i] = step
    s.ev_int[i, 0] = kind
    s.ev_int[i, 1] = v
    s.ev_int[i, 2] = c0
    s.ev_int[i, 3] = c1
    s.ev_int[i, 4] = c2
    s.ev_int[i, 5] = c3
    s.ev_angle[i, 0] = lost
    s.ev_angle[i, 1] = new


@ti.func
def parkable(s: ti.template(), e: ti.i32, step: ti.i64) -> ti.i32:
    """Whether junction e collapses on the device now: not parked already, shorter than l_T1
    or the shorter side of a pinched corner (``physics.pinch_far``), ``COLLAPSE`` by the rule
    (:func:`~t1taichi.engine.physics.short_junction_action`), away from the boundary, both
    ends untouched this step (checked again at its turn: an earlier collapse of the same step
    may have taken an end)."""
    a, b, c0, c1 = physics.junction_ends(s, e)
    ok = 0
    if s.e_park[e] < 0 and (s.length[e] < s.par[P_LT1] or physics.pinch_far(s, e) >= 0):
        if s.v_touched[a] != step and s.v_touched[b] != step and physics.inside(s, a, b, c0, c1):
            if physics.short_junction_action(s, e) == 1:
                ok = 1
    return ok


@ti.func
def _remove_from_cell(s: ti.template(), c: ti.i32, h: ti.i32):
    """Drop half-edge h from cell c's row."""
    n = s.c_ns[c]
    at = n
    for j in range(n):
        if s.c_he[c, j] == h:
            at = j
    if at < n:
        for j in range(at, n - 1):
            s.c_he[c, j] = s.c_he[c, j + 1]
        s.c_he[c, n - 1] = -1
        s.c_ns[c] = n - 1


@ti.func
def _insert_into_cell(s: ti.template(), c: ti.i32, h: ti.i32):
    """Put half-edge h back into cell c's row, after the half-edge that ends where h starts.

    Found by the topology rather than a remembered place: other junctions of the cell may
    have been parked or unparked since, in any order, shifting the places."""
    n = s.c_ns[c]
    o = s.he_org[h]
    at = n
    for j in range(n):
        if s.he_org[s.c_he[c, j] ^ 1] == o:
            at = j + 1
    j = n
    while j > at:
        s.c_he[c, j] = s.c_he[c, j - 1]
        j -= 1
    s.c_he[c, at] = h
    s.c_ns[c] = n + 1


@ti.func
def _face_other(s: ti.template(), h0: ti.i32, h1: ti.i32, not_this: ti.i32) -> ti.i32:
    """The left cell of h0 or h1 that is not ``not_this``."""
    f = s.he_face[h0]
    if f == not_this:
        f = s.he_face[h1]
    return f


@ti.func
def _touch_cells(s: ti.template(), v: ti.i32, step: ti.i64):
    """Mark the cells around vertex v as changed in this step (their geometry and their
    junctions' tensions are computed again: the block loops below)."""
    for j in ti.static(range(4)):
        h = s.v_out[v, j]
        if h >= 0:
            c = s.he_face[h]
            if c >= 0:
                s.c_touched[c] = step
                s.blk_touched[c >> MARK_SHIFT] = step


@ti.func
def _park_rows(s: ti.template(), e: ti.i32):
    """The rows of a device collapse of junction e (no move, no event, no count): its first
    end takes the merged row, the other gets degree 0, the two cells drop its half-edges.
    Returns its ends, its cells and the arms either side (for the event)."""
    h = 2 * e
    g = h + 1
    a, b, L, R = physics.junction_ends(s, e)
    # CCW arms of a after h, and of b after g
    ja = 0
    jb = 0
    for j in range(3):
        if s.v_out[a, j] == h:
            ja = j
        if s.v_out[b, j] == g:
            jb = j
    ax = s.v_out[a, (ja + 1) % 3]
    ay = s.v_out[a, (ja + 2) % 3]
    bp = s.v_out[b, (jb + 1) % 3]
    bq = s.v_out[b, (jb + 2) % 3]
    for j in ti.static(range(4)):
        s.park_row[e, j] = s.v_out[a, j]
    # the merged row ax, ay, bp, bq (CCW), from the arm with the smallest cell
    arms = ti.Vector([ax, ay, bp, bq])
    first = 0
    for j in ti.static(range(1, 4)):
        if s.he_face[arms[j]] < s.he_face[arms[first]]:
            first = j
    for j in ti.static(range(4)):
        s.v_out[a, j] = arms[(first + j) % 4]
    s.v_deg[a] = 4
    s.v_deg[b] = 0
    s.he_org[bp] = a
    s.he_org[bq] = a
    _remove_from_cell(s, L, h)
    _remove_from_cell(s, R, g)
    return a, b, L, R, ax, ay, bp, bq


@ti.func
def _moved_nearby(s: ti.template(), e: ti.i32, step: ti.i64) -> ti.i32:
    """Whether, with the fold rules on, an earlier collapse of this step moved a neighbour of
    junction e's ends: the fold test of the tension loop (:func:`t1taichi.engine.merge.
    winds_once`) is stale, and e waits a step."""
    moved = 0
    if s.par[P_TANFOLD] > 0.0:
        for side in ti.static(range(2)):
            v = s.he_org[2 * e + side]
            for j in range(s.v_deg[v]):
                if s.v_touched[s.he_org[s.v_out[v, j] ^ 1]] == step:
                    moved = 1
    return moved


@ti.func
def park(s: ti.template(), e: ti.i32, step: ti.i64):
    """Collapse junction e on the device (see the module docstring)."""
    if s.ctrl[N_EV] + 2 > EVENT_CAPACITY:
        ti.atomic_or(s.ctrl[HALT], HALT_REDO)  # the host drains the buffer first
    elif parkable(s, e, step) and not _moved_nearby(s, e, step):
        a0, b0, _, _ = physics.junction_ends(s, e)
        s.park_angle[e] = _orientation(s.x[b0] - s.x[a0])
        keep = physics.pinch_far(s, e)  # a pinched corner's side: onto its far end
        if keep == b0:
            s.x[a0] = s.x[b0]
        elif keep != a0:
            s.x[a0] = 0.5 * (s.x[a0] + s.x[b0])
        a, b, L, R, ax, ay, bp, bq = _park_rows(s, e)
        _touch_cells(s, a, step)  # all four cells: a has the merged row
        s.e_park[e] = step
        s.v_touched[a] = step
        s.v_touched[b] = step
        s.ctrl[N_PARK] += 1
        s.blk_parked[e >> MARK_SHIFT] += 1
        _emit(s, step, COLLAPSE, a, L, R, _face_other(s, ax, ay, R),
              _face_other(s, bp, bq, L), s.park_angle[e], ti.math.nan)


@ti.kernel
def repark(s: ti.template(), edges: ti.types.ndarray(), born: ti.types.ndarray(),
           angle: ti.types.ndarray()):
    """Park again, in order, junctions that were parked when a batch started (edges (n,),
    the steps of their collapses and their orientations before them): what a replay from
    the batch start needs after the host mirror's topology is uploaded.  Positions come
    from the batch-start backup afterwards."""
    ti.loop_config(serialize=True)
    for i in range(edges.shape[0]):
        e = ti.cast(edges[i], ti.i32)
        a, b, _, _, _, _, _, _ = _park_rows(s, e)
        s.e_park[e] = born[i]
        s.park_angle[e] = angle[i]
        s.v_touched[a] = born[i]
        s.v_touched[b] = born[i]
        s.ctrl[N_PARK] += 1
        s.blk_parked[e >> MARK_SHIFT] += 1


@ti.func
def parked_test(s: ti.template(), e: ti.i32, step: ti.i64, active: ti.template()):
    """The four-fold test of parked junction e's vertex: a backward decision is stored for
    :func:`unpark`, a forward one halts for the host."""
    if s.e_park[e] >= 0:
        s.park_pair[e] = -1
        v = s.he_org[2 * e]
        if s.e_park[e] != step or s.ipar[I_T1REF] != 0 or s.v_short[v] == step:
            L = s.he_face[2 * e]
            R = s.he_face[2 * e + 1]
            k, d, g = physics.split_decision(s, v, L, R, s.myo[2 * e], s.myo[2 * e + 1],
                                             s.l0[e], ti.cast(s.v_short[v] == step, ti.i32),
                                             active)
            if k >= 0:
                cp = s.he_face[s.v_out[v, (k + 1) % 4]]
                cq = s.he_face[s.v_out[v, (k + 3) % 4]]
                if (cp == L and cq == R) or (cp == R and cq == L):
                    s.park_pair[e] = k
                    s.park_dir[e] = d
                    s.blk_unpark[e >> MARK_SHIFT] = step
                    ti.atomic_or(s.ctrl[DEV], DEV_UNPARK)
                else:
                    s.park_pair[e] = FORWARD_DUE  # the host materialises it (and the split)
                    ti.atomic_or(s.ctrl[HALT], HALT_SPLIT)


@ti.func
def unpark(s: ti.template(), e: ti.i32, step: ti.i64):
    """The backward split of parked junction e (see the module docstring)."""
    k = s.park_pair[e]
    if k >= 0 and s.e_park[e] >= 0:
        if s.ctrl[N_EV] + 1 > EVENT_CAPACITY:
            ti.atomic_or(s.ctrl[HALT], HALT_REDO)
        else:
            h = 2 * e
            g = h + 1
            a, b, L, R = physics.junction_ends(s, e)
            # does a's own group (its row before the collapse) go first in pairing k?
            first = s.v_out[a, k]
            a_first = 0
            for j in ti.static(range(4)):
                if s.park_row[e, j] == first:
                    a_first = 1
            lose0 = s.he_face[s.v_out[a, k]]
            lose1 = s.he_face[s.v_out[a, (k + 2) % 4]]
            xv = s.x[a]
            half = 0.5 * s.par[P_LSPLIT] * s.park_dir[e]
            if a_first:
                s.x[a] = xv + half
                s.x[b] = xv - half
            else:
                s.x[a] = xv - half
                s.x[b] = xv + half
            for j in ti.static(range(4)):
                s.v_out[a, j] = s.park_row[e, j]
            for j in ti.static(range(3)):
                arm = s.v_out[b, j]
                if arm != g:
                    s.he_org[arm] = b
            s.v_deg[a] = 3
            s.v_deg[b] = 3
            _insert_into_cell(s, L, h)
            _insert_into_cell(s, R, g)
            if s.ipar[I_T1REF] != 0:
                s.l0[e] = 0.0  # the reference code restores a field it never wrote
            s.e_park[e] = -1
            s.park_pair[e] = -1
            s.v_touched[a] = step
            s.v_touched[b] = step
            _touch_cells(s, a, step)
            _touch_cells(s, b, step)
            s.ctrl[N_PARK] -= 1
            s.blk_parked[e >> MARK_SHIFT] -= 1
            _emit(s, step, BACKWARD, a, L, R, lose0, lose1, ti.math.nan,
                  _orientation(s.x[a] - s.x[b]))


# --- the parallel engine's loops over marked blocks ("Blocks" above) ------------------------


@ti.func
def n_blocks(n: ti.i32) -> ti.i32:
    """Blocks that n junctions or cells fill."""
    return (n + MARK_BLOCK - 1) >> MARK_SHIFT


@ti.func
def _span(b: ti.i32, n: ti.i32):
    """The first element of block b and one past its last (n: the live count)."""
    return b << MARK_SHIFT, ti.min((b + 1) << MARK_SHIFT, n)


@ti.func
def park_block(s: ti.template(), b: ti.i32, step: ti.i64):
    """:func:`park` this step's candidates in junction block b, in junction order."""
    if s.blk_cand[b] == step:
        lo, hi = _span(b, s.ctrl[N_E])
        for e in range(lo, hi):
            if s.park_cand[e] == step:
                park(s, e, step)


@ti.func
def parked_test_block(s: ti.template(), b: ti.i32, step: ti.i64, active: ti.template()):
    """:func:`parked_test` of the parked junctions in junction block b."""
    if s.blk_parked[b] > 0:
        lo, hi = _span(b, s.ctrl[N_E])
        for e in range(lo, hi):
            parked_test(s, e, step, active)


@ti.func
def unpark_block(s: ti.template(), b: ti.i32, step: ti.i64):
    """:func:`unpark` the junctions of junction block b due back, in junction order."""
    if s.blk_unpark[b] == step:
        lo, hi = _span(b, s.ctrl[N_E])
        for e in range(lo, hi):
            unpark(s, e, step)


@ti.func
def touched_geometry_block(s: ti.template(), b: ti.i32, step: ti.i64, gstep: ti.i64):
    """Geometry again of the cells in cell block b that this step's collapses or splits
    changed (``c_touched``)."""
    if s.blk_touched[b] == step:
        lo, hi = _span(b, s.ctrl[N_C])
        for c in range(lo, hi):
            if s.c_touched[c] == step:
                physics.cell_geometry(s, c, gstep)


@ti.func
def _tension_again(s: ti.template(), e: ti.i32, step: ti.i64, active: ti.template()):
    physics.junction_tension(s, e, step, active=active, topology=False, device=False,
                             check_dt=False)


@ti.func
def _touched(s: ti.template(), c: ti.i32, step: ti.i64) -> ti.i32:
    """Whether the block loops treat cell c (−1: none) as touched in this step: its mark
    and its block's (a mark left by an earlier run of the same step numbers counts only in a
    block marked now, where the loops visit it, so each junction is computed once)."""
    k = ti.max(c, 0)
    return c >= 0 and s.c_touched[k] == step and s.blk_touched[k >> MARK_SHIFT] == step


@ti.func
def touched_tension_block(s: ti.template(), b: ti.i32, step: ti.i64, active: ti.template()):
    """Length and tension again of the junctions in the rows of cell block b's touched cells:
    each once, from the lower-numbered of its two cells where both were touched."""
    if s.blk_touched[b] == step:
        lo, hi = _span(b, s.ctrl[N_C])
        for c in range(lo, hi):
            if s.c_touched[c] == step:
                for j in range(s.c_ns[c]):
                    h = s.c_he[c, j]
                    other = s.he_face[h ^ 1]
                    if c < other or not _touched(s, other, step):
                        _tension_again(s, h >> 1, step, active)


@ti.func
def parked_tension_block(s: ti.template(), b: ti.i32, step: ti.i64, active: ti.template()):
    """Length and tension again of the parked junctions in junction block b next to a touched
    cell (they are in no cell's row: :func:`touched_tension_block` misses them)."""
    if s.blk_parked[b] > 0:
        lo, hi = _span(b, s.ctrl[N_E])
        for e in range(lo, hi):
            if s.e_park[e] >= 0 and (_touched(s, s.he_face[2 * e], step) or
                                     _touched(s, s.he_face[2 * e + 1], step)):
                _tension_again(s, e, step, active)
