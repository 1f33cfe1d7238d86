"""The two topology primitives of a T1 on a :class:`~t1taichi.mesh.Tissue` (SPEC §3).

:func:`collapse_edge` merges a short junction's ends into one vertex (four-fold, or of lower
degree at a boundary corner); :func:`split_vertex` opens a four-fold vertex into a new
junction along one of its two pairings (:func:`pairing_cells`).  Both change the tissue in
place, keep the arrays compact (an element is removed by moving the last one into its slot)
and mark what they touched in the tissue's dirty sets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from t1taichi.mesh.tissue import MeshError, Tissue

__all__ = ["CollapseResult", "SplitResult", "collapse_action", "collapse_edge", "split_vertex",
           "fourfold_arms", "pairing_cells"]


@dataclass(frozen=True)
class CollapseResult:
    """What :func:`collapse_edge` did (indices after renumbering)."""

    vertex: int                   # the merged vertex
    degree: int                   # its degree: 4 (four-fold) or, at a boundary corner, 2-3
    cells_lost: tuple             # (left cell of 2e, left cell of 2e+1): they lost the contact
    cells_end: tuple              # the cells at the junction's two ends
    l0: float
    myosin_by_cell: dict          # {cell: myosin on its side of the junction}
    angle: float                  # orientation of the removed junction, [0, π)
    moved_edge: dict              # old index -> new index of the junction that moved
    moved_vertex: dict            # likewise for vertices


@dataclass(frozen=True)
class SplitResult:
    """What :func:`split_vertex` did."""

    edge: int                     # the new junction (half-edges 2e: A→B, 2e+1: B→A)
    vertex_a: int
    vertex_b: int
    cells_gained: tuple           # the two cells that the new junction separates
    cells_other: tuple            # the two cells that stay at A only / B only


def _mark_around(t: Tissue, v: int) -> None:
    """Mark v, its junctions, their other ends and its cells dirty."""
    h0 = t.vertex_half_edge(v)
    t.dirty_vertices.add(int(v))
    for h in (_arms_cw(t, h0) if h0 >= 0 else ()):
        t.dirty_edges.add(int(h) >> 1)
        t.dirty_vertices.add(int(t.he_origin[h ^ 1]))
        for f in (t.he_face[h], t.he_face[h ^ 1]):
            if f >= 0:
                t.dirty_cells.add(int(f))


def _append(arr: np.ndarray, values) -> np.ndarray:
    """``arr`` with ``values`` appended along its first axis, in amortised constant time: into
    the spare rows of the buffer ``arr`` is a prefix view of where it has them, else into a
    new buffer with half as many rows again to spare (a split appends to every array of the
    mesh; copying them each time is a pass over the whole mesh)."""
    values = np.asarray(values, arr.dtype).reshape((-1,) + arr.shape[1:])
    n, k = len(arr), len(values)
    base = arr.base
    if (isinstance(base, np.ndarray) and base.dtype == arr.dtype
            and base.shape[1:] == arr.shape[1:] and len(base) >= n + k
            and base.flags.c_contiguous and arr.flags.c_contiguous
            and base.__array_interface__["data"][0] == arr.__array_interface__["data"][0]):
        base[n:n + k] = values
        return base[:n + k]
    buf = np.empty((max(n + k, n + n // 2, 16),) + arr.shape[1:], arr.dtype)
    buf[:n] = arr
    buf[n:n + k] = values
    return buf[:n + k]


def _arms_cw(t: Tissue, h: int) -> list[int]:
    """The outgoing half-edges of the origin of h, clockwise from h (next(twin(o)) is the
    next one): the local view of ``vertex_degree``, ``vertex_boundary`` and ``he_prev``
    (prev(h) is the twin of the last), without a pass over the whole mesh."""
    arms = [h]
    cur = int(t.he_next[h ^ 1])
    while cur != h:
        if len(arms) == 4:  # also stops a walk that a corrupt mesh would never end
            raise MeshError(f"vertex {t.he_origin[h]} has degree > 4")
        arms.append(cur)
        cur = int(t.he_next[cur ^ 1])
    return arms


def _sides(t: Tissue, c: int) -> int:
    """Number of sides of cell c (0 for the outside, −1), walking its cycle."""
    return len(t.face_cycle(t.cell_he[c])) if c >= 0 else 0


def _remove_edge_slot(t: Tissue, e: int) -> dict:
    """Move the last junction into slot e (whose half-edges are unlinked); shrink.

    The half-edges that point to the moved ones are their prev (the twin of the last arm
    clockwise) and their cells' ``cell_he``: found locally, not by a search of the mesh."""
    last = t.n_edges - 1
    moved = {}
    if e != last:
        def here(h):  # where half-edge h is after the move
            return 2 * e + (h & 1) if h >> 1 == last else h

        prev = [here(_arms_cw(t, 2 * last + s)[-1] ^ 1) for s in range(2)]
        for s in range(2):
            old, new = 2 * last + s, 2 * e + s
            t.he_origin[new] = t.he_origin[old]
            t.he_face[new] = t.he_face[old]
            t.he_next[new] = t.he_next[old]
            t.myosin[new] = t.myosin[old]
            f = t.he_face[old]
            if f >= 0 and t.cell_he[f] == old:
                t.cell_he[f] = new
        for s in range(2):
            t.he_next[prev[s]] = 2 * e + s
            t.index_vertex(int(t.he_origin[2 * e + s]), 2 * e + s)
        t.l0[e] = t.l0[last]
        moved[last] = e
    n = 2 * last  # shrink to views (copying every array would cost a pass over the mesh)
    t.he_origin, t.he_face, t.he_next = t.he_origin[:n], t.he_face[:n], t.he_next[:n]
    t.myosin, t.l0 = t.myosin[:n], t.l0[:last]
    return moved


def _remove_vertex_slot(t: Tissue, v: int) -> dict:
    """Move the last vertex into slot v (which is unused); shrink."""
    last = t.n_vertices - 1
    moved = {}
    if v != last:
        t.x[v] = t.x[last]
        t.vertex_pull[v] = t.vertex_pull[last]
        h0 = t.vertex_half_edge(last)
        if h0 >= 0:
            t.he_origin[_arms_cw(t, h0)] = v
            t.index_vertex(v, h0)
        moved[last] = v
    t.x, t.vertex_pull = t.x[:last], t.vertex_pull[:last]
    return moved


def _collapse_query(t: Tissue, e: int):
    """What :func:`t1taichi.mesh.rules.short_junction_action` says of junction e, from
    local queries (each end's arms, each side's cycle), with what they found: ``(action,
    arms_a, arms_b, degrees, sides)`` (arms clockwise from the junction's half-edges)."""
    from t1taichi.mesh.rules import short_junction_action

    h, g = 2 * e, 2 * e + 1
    L, R = int(t.he_face[h]), int(t.he_face[g])
    arms_a, arms_b = _arms_cw(t, h), _arms_cw(t, g)
    deg = (len(arms_a), len(arms_b))
    bnd = tuple(any(t.he_face[o] < 0 for o in arms) for arms in (arms_a, arms_b))
    ns = (_sides(t, L), _sides(t, R))
    return short_junction_action((L, R), deg, bnd, ns), arms_a, arms_b, deg, ns


def collapse_action(t: Tissue, e: int) -> int:
    """:func:`t1taichi.mesh.rules.short_junction_action` for junction e, found without a
    pass over the mesh (its ends' arms and its sides' cycles)."""
    return _collapse_query(t, e)[0]


def collapse_edge(t: Tissue, e: int) -> CollapseResult:
    """Merge the two ends of junction e at its midpoint (SPEC §3.1; on the boundary too).

    Allowed when :func:`t1taichi.mesh.rules.short_junction_action` says ``COLLAPSE``;
    otherwise MeshError, tissue unchanged.  The merged vertex keeps a pull if either end had
    one.  Its degree is ``deg(a) + deg(b) − 2``: 4 (a four-fold vertex, also on the boundary)
    unless an end was a two-fold boundary corner.
    """
    from t1taichi.mesh.rules import ACTION_NAMES, COLLAPSE

    if not 0 <= e < t.n_edges:
        raise MeshError(f"junction {e} does not exist ({t.n_edges} junctions)")
    h, g = 2 * e, 2 * e + 1
    a, b = int(t.he_origin[h]), int(t.he_origin[g])
    L, R = int(t.he_face[h]), int(t.he_face[g])
    action, arms_a, arms_b, deg, ns = _collapse_query(t, e)
    if action != COLLAPSE:
        why = {"resolve": f"an end is four-fold (degrees {deg[0]}, {deg[1]}): no degree > 4",
               "wait": ("a side is a triangle, which would be left with two sides"
                        if min(n for c, n in zip((L, R), ns, strict=True) if c >= 0) <= 3 else
                        "both ends are on the boundary: the patch would be pinched")}
        raise MeshError(f"junction {e} may not collapse: {why[ACTION_NAMES[action]]}")
    hp, hn = arms_a[-1] ^ 1, int(t.he_next[h])
    gp, gn = arms_b[-1] ^ 1, int(t.he_next[g])
    end_a = int(t.he_face[hp ^ 1])
    end_b = int(t.he_face[gp ^ 1])
    d = t.x[b] - t.x[a]
    angle = float(math.atan2(d[1], d[0]) % math.pi)
    result_l0 = float(t.l0[e])
    mbc = {L: float(t.myosin[h]), R: float(t.myosin[g])}  # the outside's is 0
    # unlink the junction, merge b into a at the midpoint
    t.he_next[hp] = hn
    t.he_next[gp] = gn
    if L >= 0 and t.cell_he[L] == h:
        t.cell_he[L] = hn
    if R >= 0 and t.cell_he[R] == g:
        t.cell_he[R] = gn
    t.x[a] = 0.5 * (t.x[a] + t.x[b])
    if t.vertex_pull[a] == 0:
        t.vertex_pull[a] = t.vertex_pull[b]
    t.he_origin[arms_b] = a  # b's outgoing half-edges
    t.he_origin[h] = a
    t.he_origin[g] = a
    t.index_vertex(a, arms_a[1] if len(arms_a) > 1 else arms_b[1])
    moved_e = _remove_edge_slot(t, e)
    moved_v = _remove_vertex_slot(t, b)
    a_new = moved_v.get(a, a)
    _mark_around(t, a_new)
    for new in moved_e.values():
        t.dirty_edges.add(new)
        for s in range(2):
            t.dirty_vertices.add(int(t.he_origin[2 * new + s]))
            f = t.he_face[2 * new + s]
            if f >= 0:
                t.dirty_cells.add(int(f))
    for new in moved_v.values():
        if new < t.n_vertices:
            _mark_around(t, new)
    t.dirty_cells.update(c for c in (L, R) if c >= 0)
    return CollapseResult(vertex=int(a_new), degree=int(deg[0] + deg[1] - 2),
                          cells_lost=(L, R), cells_end=(end_a, end_b),
                          l0=result_l0, myosin_by_cell=mbc, angle=angle, moved_edge=moved_e,
                          moved_vertex=moved_v)


def fourfold_arms(t: Tissue, v: int) -> np.ndarray:
    """(4,) outgoing half-edges of four-fold vertex v, CCW (as ``vertex_outgoing``)."""
    arms = t.vertex_outgoing_rows([v])[0]
    if np.any(arms < 0):
        raise MeshError(f"vertex {v} is not four-fold (degree {np.count_nonzero(arms >= 0)})")
    return arms


def pairing_cells(t: Tissue, v: int, k: int):
    """For pairing k of four-fold vertex v: (cells that gain the new junction, the others).

    Arms (k, k+1) go to new vertex A, arms (k+2, k+3) to B; the new junction separates
    ``he_face[arm k+1]`` and ``he_face[arm k+3]``.
    """
    arms = fourfold_arms(t, v)
    f = t.he_face[arms]
    return ((int(f[(k + 1) % 4]), int(f[(k + 3) % 4])), (int(f[k % 4]), int(f[(k + 2) % 4])))


def split_vertex(t: Tissue, v: int, k: int, direction, length: float, l0: float,
                 myosin_by_cell: dict) -> SplitResult:
    """Split four-fold vertex v with pairing k along ``direction`` (SPEC §3.2).

    A (keeps index v) moves to x_v + length/2 d̂ with arms (k, k+1); B (a new vertex, last
    index) to x_v − length/2 d̂ with arms (k+2, k+3); the new junction (last index) gets
    ``l0`` and the myosin ``myosin_by_cell[cell]`` on each cell's side (0 on the outside's).
    A four-fold vertex on the boundary splits too; a pull it had stays with those of A and B
    that are still on the boundary.
    """
    if k not in (0, 1):
        raise MeshError(f"pairing {k} is not 0 or 1")
    arms = fourfold_arms(t, v)
    d = np.asarray(direction, np.float64)
    norm = float(np.hypot(d[0], d[1]))
    if not norm > 0:
        raise MeshError(f"split direction {direction} has no length")
    d = d / norm
    a0, a1, a2, a3 = (int(arms[(k + j) % 4]) for j in range(4))
    P, Q = int(t.he_face[a1]), int(t.he_face[a3])
    others = (int(t.he_face[a0]), int(t.he_face[a2]))
    myosin_by_cell = {**myosin_by_cell, -1: 0.0}
    missing = {P, Q} - set(myosin_by_cell)
    if missing:
        raise MeshError(f"myosin_by_cell lacks cells {sorted(missing)} of the new junction")
    # the half-edges entering v in P and Q: prev(a1) = twin(a2), prev(a3) = twin(a0) (the arms
    # are CCW, rotation h -> twin(prev(h))), found without the whole prev array
    in_p = a2 ^ 1
    in_q = a0 ^ 1
    B = t.n_vertices
    e = t.n_edges
    n0, n1 = 2 * e, 2 * e + 1
    xv = t.x[v].copy()
    t.x = _append(t.x, xv - 0.5 * length * d)
    t.x[v] = xv + 0.5 * length * d
    pull = t.vertex_pull[v]
    a_out = -1 in (int(t.he_face[a0]), int(t.he_face[a1]), Q)  # faces around A: a0, a1, new
    b_out = -1 in (int(t.he_face[a2]), int(t.he_face[a3]), P)
    t.vertex_pull[v] = pull if a_out else 0
    t.vertex_pull = _append(t.vertex_pull, pull if b_out else 0)
    t.he_origin = _append(t.he_origin, [v, B])
    t.he_face = _append(t.he_face, [Q, P])
    t.he_next = _append(t.he_next, [a3, a1])
    t.myosin = _append(t.myosin, [float(myosin_by_cell[Q]), float(myosin_by_cell[P])])
    t.l0 = _append(t.l0, float(l0))
    t.he_next[in_q] = n0
    t.he_next[in_p] = n1
    t.he_origin[a2] = B
    t.he_origin[a3] = B
    t.index_vertex(v, n0)
    t.index_vertex(B, n1)
    for vv in (v, B):
        _mark_around(t, vv)
    return SplitResult(edge=e, vertex_a=int(v), vertex_b=int(B), cells_gained=(P, Q),
                       cells_other=others)
