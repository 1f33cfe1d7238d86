"""The hexagonal inclusion of the paper's Figs. 2–5 (SPEC §4)."""

from __future__ import annotations

import math

import numpy as np

from t1taichi.config import CellType
from t1taichi.frame import inclusion_cells
from t1taichi.mesh.tissue import Tissue

__all__ = ["hexagonal_patch", "central_pair", "hex_special_junctions"]


def hexagonal_patch(n_columns: int = 15, n_rows: int = 11, a: float = 1.0,
                    m_init: float = 0.5) -> Tissue:
    """Columns of flat-topped regular hexagons of side ``a``, alternating ``n_rows`` and
    ``n_rows − 1`` cells (158 cells for the defaults), with the inclusion's cell types.

    The coordinates are those of the authors' input ``ajm_honeycomb_14LR.json``: the central
    horizontal junction runs from (1, 0) to (2, 0) (for a = 1, 15 columns) and is shared by
    the two central active cells; the active cells are those two and the two at its ends,
    buffer cells the 10 around them, passive the rest.  Pulled vertices: the outer-side
    vertices of the leftmost (−1) and rightmost (+1) columns without the two corners at the
    top and bottom of each column (21 per side).

    Parameters
    ----------
    n_columns : int
        Odd number of columns; the inclusion is centred when ``n_columns % 4 == 3``.
    n_rows : int
        Odd number of cells in the even columns (the odd ones have one fewer).
    a : float
        Side length (a).
    m_init : float
        Initial myosin on every half-edge.

    Examples
    --------
    >>> t = hexagonal_patch()
    >>> t.n_cells, [int((t.cell_type == k).sum()) for k in CellType]
    (158, [144, 10, 4])
    """
    if n_columns < 3 or n_columns % 2 == 0:
        raise ValueError(f"n_columns = {n_columns}: expected an odd number >= 3")
    if n_rows < 3 or n_rows % 2 == 0:
        raise ValueError(f"n_rows = {n_rows}: expected an odd number >= 3")
    s3 = math.sqrt(3.0)
    # the left end cell of the inclusion sits in an even (long) column at the origin; the
    # inclusion is centred exactly when n_columns % 4 == 3 (7, 11, 15, ...)
    mid = n_columns // 2 - 1
    mid -= mid % 2
    x0 = -1.5 * mid                    # that cell is centred at the origin
    centres = []
    for i in range(n_columns):
        n = n_rows if i % 2 == 0 else n_rows - 1
        off = (n_rows - 1) / 2 if i % 2 == 0 else (n_rows - 2) / 2
        for j in range(n):
            centres.append((x0 + 1.5 * i, (j - off) * s3))
    centres = np.array(centres) * a
    ang = np.arange(6) * math.pi / 3
    corners = centres[:, None, :] + a * np.stack([np.cos(ang), np.sin(ang)], axis=1)[None]
    pts = corners.reshape(-1, 2)
    key = np.round(pts / a * 1e6).astype(np.int64)
    _, first, inv = np.unique(key[:, 0] * 10**12 + key[:, 1], return_index=True,
                              return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    x = pts[first[order]]
    cells = rank[inv].reshape(-1, 6)
    t = Tissue.from_polygons(x, [list(c) for c in cells], m_init=m_init)
    # types: the inclusion around the central junction
    cen = t.cell_centroids()
    near = np.hypot(cen[:, 0] - 1.5 * a, cen[:, 1]) < 1.6 * a
    active = np.flatnonzero(near)
    ctype = np.full(t.n_cells, CellType.PASSIVE, np.int8)
    ctype[active] = CellType.ACTIVE
    ec = t.edge_cells()
    touch = np.isin(ec, active)
    nb = np.unique(ec[touch.any(axis=1)])
    nb = nb[(nb >= 0) & (ctype[np.maximum(nb, 0)] == CellType.PASSIVE)]
    ctype[nb] = CellType.BUFFER
    t.cell_type = ctype
    # pulled: outer-side vertices of the first and last columns, without the column corners
    xmin, xmax = x[:, 0].min(), x[:, 0].max()
    ymax = np.abs(x[:, 1]).max()
    pull = np.zeros(t.n_vertices, np.int8)
    corner = np.abs(np.abs(x[:, 1]) - ymax) < 1e-9 * a
    left = (x[:, 0] <= xmin + 0.5 * a + 1e-9 * a) & ~corner
    right = (x[:, 0] >= xmax - 0.5 * a - 1e-9 * a) & ~corner
    pull[left] = -1
    pull[right] = 1
    t.vertex_pull = pull
    t.validate()
    return t


def central_pair(tissue: Tissue) -> tuple[int, int] | None:
    """The two cells sharing the central junction of a hexagonal inclusion, or None.

    :func:`t1taichi.frame.inclusion_cells` of the tissue (call it before any T1).  Cell
    indices never change during a run, so the pair holds for every frame.
    """
    cells = inclusion_cells({"cell_type": tissue.cell_type, "edge_cells": tissue.edge_cells()})
    return None if cells is None else cells.central


def hex_special_junctions(tissue: Tissue) -> tuple[int, tuple[int, int, int, int]]:
    """(central junction, the four shoulder junctions) of a hexagonal inclusion.

    Shoulders are the junctions shared by two active cells other than the central one.
    Junction indices change with T1s: call this on the current tissue.

    Raises
    ------
    ValueError
        If the tissue has no hexagonal inclusion (four active cells around a junction).
    """
    pair = central_pair(tissue)
    if pair is None:
        raise ValueError("the tissue has no hexagonal inclusion (4 active cells around a "
                         "central junction)")
    active = np.flatnonzero(tissue.cell_type == CellType.ACTIVE)
    ec = tissue.edge_cells()
    both = np.flatnonzero(np.isin(ec, active).all(axis=1))
    central = [int(e) for e in both if set(ec[e]) == set(pair)]
    shoulders = tuple(int(e) for e in both if set(ec[e]) != set(pair))
    if len(central) != 1 or len(shoulders) != 4:
        raise ValueError("the tissue's active cells do not form the hexagonal inclusion "
                         f"(found {len(central)} central and {len(shoulders)} shoulder "
                         "junctions)")
    return central[0], shoulders
