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
    side can swing past in one step).  The shorter of the two
    sides is then treated as a junction shorter than l_T1 — the same actions, in the same
    order — except that a collapse puts the merged vertex on that side's far end, which is
    where the longer side touches it when the corner closes (the vertex meets the other
    junction; the pinched vertex, left between two cells, is removed).  So a pinched corner
    resolves as a collapse and then the four-fold test, like any other T1.
    :func:`pinched_corners` finds them; the device's copy is
    :func:`t1taichi.engine.physics.pinched_corner`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["WAIT", "COLLAPSE", "RESOLVE", "ACTION_NAMES", "short_junction_action",
           "short_junction_actions", "pinched_corners", "FOLD_WINDOW"]

WAIT, COLLAPSE, RESOLVE = 0, 1, 2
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
    less than the window); the smallest r first (the device's arithmetic, in its order).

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
            if dot > 0.0 and cross < best * dot and cross > -tan_fold * dot:
                best = cross / dot
                if e_out[0] * e_out[0] + e_out[1] * e_out[1] <= \
                        e_in[0] * e_in[0] + e_in[1] * e_in[1]:
                    pin[c], far[c] = h, dest[h]
                else:
                    pin[c], far[c] = hp, org[hp]
            e_in = e_out
            hp = h
    return pin, far
