"""What happens to a junction shorter than l_T1 (SPEC §3, docs/MODEL.md "Short junctions").

This module is the host's home of the rule; the device applies the same rule in
:func:`t1taichi.engine.physics.short_junction_action` (Taichi code cannot call numpy code, so
the few comparisons are written twice; ``tests/mesh/test_rules.py`` checks on meshes with every
case that both give the same answer for every junction).

A junction shorter than l_T1 gets one of these actions, tried in this order:

``RESOLVE``
    An end is a four-fold vertex: collapsing would make a five-fold vertex, which this model
    never forms.  The four-fold vertex is split first, in its more unstable pairing even when
    neither pairing grows (a forced resolution, as a rosette resolves by successive T1s;
    Spencer, Jabeen & Lubensky 2017); the short junction, now between three-fold vertices,
    collapses in a later step.
``WAIT``
    A cell on either side is a triangle (a collapse would leave it two sides), or both ends
    lie on the boundary while the junction is inside the patch (a collapse would pinch the
    patch into two).  Nothing happens; the crossing guard stays the last line of defence.
``COLLAPSE``
    Everything else, on the boundary too: the two ends merge at the midpoint.  Inside the
    patch, or for an inside junction with one end on the boundary, that makes a four-fold
    vertex (on the boundary, the outside is one of its four faces) which the four-fold test
    resolves like any other: backward, or forward, which for a boundary vertex moves a cell
    onto or off the boundary (a boundary T1, as in tyssue).  A junction on the boundary whose
    ends are three-fold likewise makes a four-fold vertex; one with a two-fold end (a corner)
    makes a vertex of degree 2–3, a plain merge: the cell inside loses a side, and no
    four-fold record is kept.

A vertex touched by a topology change in the current step is left for the next step.

Pinched corners
    A cell corner narrower than ``ModelParams.min_corner`` (5° by default) is about to fold:
    its two sides would swing past each other and turn the corner inside out while the cell's
    area stays positive (strong cables do this in random patches).  A corner that has just
    turned inside out — its angle within :data:`FOLD_WINDOW` below 360° — counts too (a short
    side can swing past in one step), and so does a corner turned further (an angle between
    270° and 360°) at a vertex that is folded, whose arms wind around it twice: a collapse
    whose every merge place folds leaves such a vertex, and the forward split that follows
    can too (traced in a random patch: a 318.6° corner that stayed folded for 75 t*).  The
    window alone cannot tell such a corner from a cell's deep concave corner at a vertex that
    is not folded, which is left alone.  The shorter of the two
    sides is then treated as a junction shorter than l_T1 — the same actions, in the same
    order — except that a collapse puts the merged vertex on that side's far end, which is
    where the longer side touches it when the corner closes (the vertex meets the other
    junction; the pinched vertex, left between two cells, is removed).  So a pinched corner
    resolves as a collapse and then the four-fold test, like any other T1.
    :func:`pinched_corners` finds them; the device's copy is in
    :func:`t1taichi.engine.physics.cell_geometry`.

    The outside counts as a cell here: a corner of the patch's outline narrower than
    ``min_corner`` is a crack in the boundary closing (two boundary junctions swinging onto
    each other).  Its shorter side, a boundary junction, is treated the same way, by the
    boundary rows of the table; a collapse keeps its far end, so the crack closes by the
    length of that side.  Only narrow corners count: an outline's corner just short of 360°
    is the tip of a narrow cell, whose own corner is pinched.  :func:`pinched_outline` finds
    them; the device's copy is :func:`t1taichi.engine.physics.outline_far`.

Where the ends merge
    A collapse merges the two corners that each of its two cells has at the junction's ends
    into one.  When a cell's two corners add up to less than 180° (a narrow corner at one end,
    and the cell's next side, beyond it, short too) the merged corner comes out negative at
    the midpoint: the four-fold vertex would be born folded, its arms out of their cyclic
    order.  So the merged vertex goes to its usual place (the midpoint; a pinched corner's
    side: its far end) if its arms wind once around it there, else to the junction's first
    end, else to its other end, where its arms must wind once and no neighbour's arms may
    wind more often than before (:func:`merge_vertex`; an end moves by up to l < l_T1).
    Where all three fold, the merged vertex goes to the usual place, as without the rule, and
    the four-fold test resolves it like any other (a collapse that waited instead was seen to
    leave the junction short and the mesh folding anyway, docs/MODEL.md).  The rule is on
    with the pinched corners (``min_corner > 0``).  The kernels test the usual place
    (:func:`winds_once`; the device's copy is :func:`t1taichi.engine.merge.winds_once`) and
    hand a collapse that fails it to the host's T1 pass, which applies the rest.
"""

from __future__ import annotations

import numpy as np

__all__ = ["WAIT", "COLLAPSE", "RESOLVE", "ACTION_NAMES", "short_junction_action",
           "short_junction_actions", "pinched_corners", "vertex_folded", "pinched_outline",
           "FOLD_WINDOW",
           "MIDPOINT", "FOLDS", "merge_vertex", "merge_position", "winds_once"]

WAIT, COLLAPSE, RESOLVE = 0, 1, 2
#: :func:`merge_vertex` results that are not a vertex: merge at the midpoint; every place folds.
MIDPOINT, FOLDS = -1, -2
#: A corner turned inside out by less than this (degrees: its angle is in (360° − this, 360°))
#: is a pinched corner too: one whose sides swung past each other within a step, faster than
#: the per-step test of ``min_corner`` can see (a short side turns by up to ≈ 17° a step).
FOLD_WINDOW = 30.0
ACTION_NAMES = ("wait", "collapse", "resolve")


def short_junction_action(cells, degrees, boundary, sides) -> int:
    """The action for one junction shorter than l_T1.

    Parameters
    ----------
    cells : (int, int)
        The cells on its two sides (−1 for the outside).
    degrees : (int, int)
        Degrees of its two end vertices.
    boundary : (bool, bool)
        Whether each end touches the outside.
    sides : (int, int)
        Number of sides of each cell (ignored for the outside).

    Returns
    -------
    int
        ``WAIT``, ``COLLAPSE`` or ``RESOLVE``.
    """
    (c0, c1), (d0, d1), (b0, b1), (n0, n1) = cells, degrees, boundary, sides
    if d0 == 4 or d1 == 4:
        return RESOLVE
    if (c0 >= 0 and n0 <= 3) or (c1 >= 0 and n1 <= 3):
        return WAIT
    if c0 >= 0 and c1 >= 0 and b0 and b1:
        return WAIT
    return COLLAPSE


def short_junction_actions(tissue, edges=None) -> np.ndarray:
    """:func:`short_junction_action` for junctions of a tissue (all of them by default),
    as an (n,) int8 array."""
    edges = np.arange(tissue.n_edges) if edges is None else np.asarray(edges, np.int64)
    ev = tissue.edge_vertices()[edges]
    cells = tissue.edge_cells()[edges]
    deg = tissue.vertex_degree()[ev]
    bnd = tissue.vertex_boundary()[ev]
    ns = tissue.cell_nsides()[np.maximum(cells, 0)]
    return np.array([short_junction_action(cells[i], deg[i], bnd[i], ns[i])
                     for i in range(len(edges))], np.int8)


def pinched_corners(tissue, min_corner: float) -> tuple[np.ndarray, np.ndarray]:
    """The pinched corner of each cell: its corner narrowest below ``min_corner``.

    A corner of cell c at vertex v lies between its sides v→next (``e_out``) and v→prev
    (``−e_in``); with ``r = (e_in × e_out) / (−e_in · e_out)`` and ``−e_in · e_out > 0`` it is
    pinched when ``−tan(FOLD_WINDOW) < r < tan θ`` (narrower than θ, or turned inside out by
    less than the window), or when ``r < tan θ`` at a vertex that is folded
    (:func:`vertex_folded`: its corners wind twice, ones past the window included); the
    smallest r first (the device's arithmetic, in its order).

    Parameters
    ----------
    tissue : Tissue
    min_corner : float
        θ in degrees (0: no corner is pinched).

    Returns
    -------
    half_edge, far : (C,) int64
        Per cell: the half-edge (of that cell) of the corner's shorter side (the outgoing one
        on a tie) and that side's far end (the vertex a collapse keeps), −1 without a
        pinched corner.
    """
    nc = tissue.n_cells
    pin = np.full(nc, -1, np.int64)
    far = np.full(nc, -1, np.int64)
    tan_min = np.tan(np.radians(min_corner))
    if not tan_min > 0:
        return pin, far
    tan_fold = np.tan(np.radians(FOLD_WINDOW))
    hs = tissue.cell_hedges_rows(np.arange(nc), int(tissue.cell_nsides().max()))
    org = tissue.he_origin
    dest = tissue.he_dest()
    x = tissue.x
    for c in range(nc):
        row = hs[c][hs[c] >= 0]
        best = tan_min
        hp = int(row[-1])
        e_in = x[dest[hp]] - x[org[hp]]
        for h in row:
            h = int(h)
            e_out = x[dest[h]] - x[org[h]]
            cross = e_in[0] * e_out[1] - e_in[1] * e_out[0]
            dot = -(e_in[0] * e_out[0] + e_in[1] * e_out[1])
            if dot > 0.0 and cross < best * dot and \
                    (cross > -tan_fold * dot or vertex_folded(tissue, int(org[h]))):
                best = cross / dot
                if e_out[0] * e_out[0] + e_out[1] * e_out[1] <= \
                        e_in[0] * e_in[0] + e_in[1] * e_in[1]:
                    pin[c], far[c] = h, dest[h]
                else:
                    pin[c], far[c] = hp, org[hp]
            e_in = e_out
            hp = h
    return pin, far


def vertex_folded(tissue, v: int) -> bool:
    """Whether vertex v's arms wind around it other than once (its cells' corners there add
    up to 720°: the mesh is folded at v).  The device's copy is
    :func:`t1taichi.engine.merge.vertex_folded`."""
    row = tissue.vertex_outgoing_rows(np.array([v]))[0]
    return not _winds_once(tissue, [int(k) for k in row if k >= 0], tissue.x[v])


def pinched_outline(tissue, min_corner: float, l_T1: float) -> np.ndarray:
    """The far end of each boundary junction that is the shorter side of a pinched corner of
    the patch's outline (the outside's corner at one of its ends), −1 for the others.

    The same test as :func:`pinched_corners` on the outside's corners: at the junction's end
    b (coming from a), with the outside's next side; then at a, with its previous side; of
    the two, the narrower (a tie goes to the outgoing side, as in a cell); junctions shorter
    than l_T1 are left out (they are short anyway).  Unlike a cell's, a corner of the
    outline just turned inside out does not count: the outline's corner of 330–360° at the
    tip of a narrow cell is not folded (that cell's own corner is then narrow, and pinched).
    The device's copy is :func:`t1taichi.engine.physics.outline_far`, in the same order.

    Parameters
    ----------
    tissue : Tissue
    min_corner : float
        θ in degrees (0: no corner is pinched).
    l_T1 : float
        The T1 threshold (a).

    Returns
    -------
    far : (E,) int64
        The end a collapse keeps, −1 where the junction is not such a side.
    """
    far = np.full(tissue.n_edges, -1, np.int64)
    tan_min = np.tan(np.radians(min_corner))
    if not tan_min > 0:
        return far
    x, org, face = tissue.x, tissue.he_origin, tissue.he_face
    out = tissue.vertex_outgoing()
    on_boundary = (face[0::2] < 0) | (face[1::2] < 0)
    for e in np.flatnonzero(on_boundary & (tissue.edge_lengths() >= l_T1)):
        h = 2 * e if face[2 * e] < 0 else 2 * e + 1
        a, b = int(org[h]), int(org[h ^ 1])
        d = x[b] - x[a]
        dd = d[0] * d[0] + d[1] * d[1]
        best = tan_min
        for g in out[b][out[b] >= 0]:
            if face[g] < 0:
                e_out = x[org[g ^ 1]] - x[b]
                cross = d[0] * e_out[1] - d[1] * e_out[0]
                dot = -(d[0] * e_out[0] + d[1] * e_out[1])
                if dot > 0.0 and best * dot > cross >= 0.0 and \
                        dd < e_out[0] * e_out[0] + e_out[1] * e_out[1]:
                    best = cross / dot
                    far[e] = a
        for g in out[a][out[a] >= 0]:
            if face[g ^ 1] < 0:
                e_in = x[a] - x[org[g ^ 1]]
                cross = e_in[0] * d[1] - e_in[1] * d[0]
                dot = -(e_in[0] * d[0] + e_in[1] * d[1])
                if dot > 0.0 and best * dot > cross >= 0.0 and \
                        dd <= e_in[0] * e_in[0] + e_in[1] * e_in[1]:
                    best = cross / dot
                    far[e] = b
    return far


def merge_vertex(tissue, e: int, keep: int = -1, unfold: bool = True) -> int:
    """Where junction e's two ends merge in a collapse (see "Where the ends merge" above).

    The usual place (the midpoint, or ``keep``) is taken when the merged vertex's arms wind
    once around it there (:func:`winds_once`, the test the kernels make); an end, when they
    do and no neighbour's arms wind more often than before.

    Parameters
    ----------
    tissue : Tissue
    e : int
        The junction (its ends are three-fold or fewer: ``short_junction_action`` said
        ``COLLAPSE``).
    keep : int
        The end a pinched corner's side keeps (:func:`pinched_corners`), or −1.
    unfold : bool
        Apply the fold test (False: the usual place, as without the rule).

    Returns
    -------
    int
        The end whose position the merged vertex takes, ``MIDPOINT``, or ``FOLDS`` (every
        place folds a vertex: the collapse takes the usual place).
    """
    h = 2 * e
    a, b = int(tissue.he_origin[h]), int(tissue.he_origin[h + 1])
    first = keep if keep >= 0 else MIDPOINT
    if not unfold:
        return first
    org, x = tissue.he_origin, tissue.x  # the far end of half-edge k is org[k ^ 1]
    arms = _merged_arms(tissue, e)
    if _winds_once(tissue, arms, merge_position(tissue, e, first)):
        return first
    around = []  # per neighbour: itself, its arm's end (a or b) and the ends either side
    far = [int(org[k ^ 1]) for k in arms]
    for k, u, row in zip(arms, far, tissue.vertex_outgoing_rows(np.array(far)), strict=True):
        row = [int(r) for r in row if r >= 0]
        j = row.index(k ^ 1)
        around.append((u, int(org[k]), int(org[row[j - 1] ^ 1]),
                       int(org[row[(j + 1) % len(row)] ^ 1])))
    for where in ((MIDPOINT, b if keep == a else a) if keep >= 0 else (a, b)):
        xm = merge_position(tissue, e, where)
        if not _winds_once(tissue, arms, xm):
            continue
        for u, end, before, after in around:
            # the neighbour's winding changes only at its arm to the merged vertex
            moved = np.array([xm if w in (a, b) else x[w] for w in (before, end, after)])
            if _back(moved - x[u]) > _back(x[[before, end, after]] - x[u]):
                break
        else:
            return where
    return FOLDS


def winds_once(tissue, e: int, x_merged) -> bool:
    """Whether the arms of junction e's merged vertex, put at ``x_merged`` (2,), wind once
    around it: counter-clockwise, exactly one step between consecutive arms goes back in
    (pseudo-)angle.  The device's copy is :func:`t1taichi.engine.merge.winds_once`."""
    return _winds_once(tissue, _merged_arms(tissue, e), x_merged)


def _winds_once(tissue, arms, x_merged) -> bool:
    """:func:`winds_once` for the merged vertex's arms ``arms`` (:func:`_merged_arms`)."""
    th = _angle(tissue.x[tissue.he_origin[np.array(arms) ^ 1]] - x_merged)
    return int(np.count_nonzero(np.roll(th, 1) >= th)) == 1


def _merged_arms(tissue, e: int) -> list[int]:
    """The merged vertex's outgoing half-edges, counter-clockwise: a's after 2e, then b's after
    2e + 1."""
    h = 2 * e
    arms = []
    ends = (tissue.he_origin[h], tissue.he_origin[h + 1])
    for row, own in zip(tissue.vertex_outgoing_rows(np.array(ends)), (h, h + 1), strict=True):
        row = [int(k) for k in row if k >= 0]
        j = row.index(own)
        arms += row[j + 1:] + row[:j]
    return arms


def merge_position(tissue, e: int, where: int) -> np.ndarray:
    """The position (2,) of junction e's merged vertex for a :func:`merge_vertex` result
    (an end, or ``MIDPOINT``)."""
    h = 2 * e
    if where == MIDPOINT:
        return 0.5 * (tissue.x[tissue.he_origin[h]] + tissue.x[tissue.he_origin[h + 1]])
    return tissue.x[where].copy()


def _angle(d) -> np.ndarray:
    """Pseudo-angles in [0, 4) of the directions d (n, 2): increasing counter-clockwise from +x
    like the angle, without trigonometry (the device's arithmetic)."""
    d = np.asarray(d, np.float64)
    p = d[:, 1] / (np.abs(d[:, 0]) + np.abs(d[:, 1]))
    return np.where(d[:, 0] < 0.0, 2.0 - p, np.where(d[:, 1] < 0.0, 4.0 + p, p))


def _back(d) -> int:
    """Of the two steps between three consecutive arms d (3, 2), how many go back in angle (a
    vertex's arms wind once around it when exactly one step of the whole cycle does)."""
    th = _angle(d)
    return int(th[0] >= th[1]) + int(th[1] >= th[2])
