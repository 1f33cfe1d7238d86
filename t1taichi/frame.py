"""The frame, one recorded state of a run, and the polygon geometry of its cells.

A *frame* is a dict of numpy arrays and scalars, documented in ``docs/FORMAT.md``: what
``Simulation.snapshot()`` returns and what the HDF5 reader (``Trajectory[i]``) gives back.
Its keys:

=================  ============  =========================================================
key                shape         meaning
=================  ============  =========================================================
``x``              (V, 2)        vertex positions, float64, units of a
``f_ext``          (V, 2)        external force on each vertex, units of f*
``vertex_pull``    (V,)          −1 pulled to −x, +1 pulled to +x, 0 free
``cell_offsets``   (C + 1,)      CSR offsets of the cells' vertices
``cell_vertices``  (n,)          CSR vertex indices, each cell counter-clockwise
``cell_type``      (C,)          :class:`t1taichi.config.CellType` codes
``edge_vertices``  (E, 2)        the two end vertices of each junction
``edge_cells``     (E, 2)        the two cells of each junction, −1 for the outside
``l0``             (E,)          rest lengths, units of a
``myosin``         (E, 2)        myosin on each side, aligned with ``edge_cells``
``tension``        (E,)          junction tensions, units of f*
``ff_vertex``      (K,)          four-fold vertices
``ff_cells``       (K, 2)        the pair of cells each collapsed junction separated
``ff_myosin``      (K, 2)        that junction's stored myosin
``ff_l0``          (K,)          that junction's stored rest length, units of a
``cell_copy``      (C,)          ensemble copy of each cell (packed ensembles only)
``t``              scalar        simulated time, units of t*
``step``           scalar        step number
``phase``          scalar        1 pulling, 2 active
=================  ============  =========================================================

What both the host mesh and the analysis read from these arrays is computed here, once:

- the cells' area moments, :func:`polygon_moments` for CSR cells (frames) and
  :func:`side_moments` for the same sums over a half-edge mesh's sides (the host
  :class:`~t1taichi.mesh.tissue.Tissue` and the NumPy reference engine);
- the hexagonal inclusion's cells, :func:`inclusion_cells` (the analysis finds them in a
  frame, :func:`t1taichi.mesh.central_pair` in a tissue).

Importing this module loads numpy only, never Taichi.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t1taichi.config import CellType

__all__ = ["InclusionCells", "cell_areas", "cell_centroids", "csr_sides", "inclusion_cells",
           "polygon_moments", "side_moments"]


def csr_sides(cell_offsets):
    """The sides of CSR cells: each CSR entry's cell and the entry of the next vertex.

    Side ``k`` of the cells runs from vertex ``cell_vertices[k]`` to
    ``cell_vertices[nxt[k]]``; the last vertex of a cell wraps to its first.

    Parameters
    ----------
    cell_offsets : (n_cells + 1,) int
        CSR offsets of each cell's vertices.

    Returns
    -------
    cell : (n,) int64
        The cell of each CSR entry.
    nxt : (n,) int64
        The CSR entry of the next vertex counter-clockwise around that cell.

    Raises
    ------
    ValueError
        If a cell has fewer than three vertices.
    """
    offsets = np.asarray(cell_offsets, dtype=np.int64)
    counts = np.diff(offsets)
    if np.any(counts < 3):
        bad = int(np.flatnonzero(counts < 3)[0])
        raise ValueError(f"cell {bad} has {int(counts[bad])} vertices; a polygon needs 3")
    cell = np.repeat(np.arange(len(counts)), counts)
    nxt = np.arange(1, len(cell) + 1)
    nxt[offsets[1:] - 1] = offsets[:-1]          # the last vertex of a cell wraps to its first
    return cell, nxt


def side_moments(x, cell, tail, head, n_cells: int, origin=None, order: int = 1):
    """Area moments of polygons given by their directed sides, in any order (shoelace).

    Each polygon is the set of its sides ``tail → head`` (the polygon on the left), as the
    inner half-edges of a half-edge mesh or the entries of a CSR cell list are.

    Parameters
    ----------
    x : (n_vertices, 2) float64
        Vertex positions, units of a.
    cell, tail, head : (n_sides,) int
        The polygon of each side and its first and second vertex.
    n_cells : int
        Number of polygons.
    origin : (n_cells, 2) float64, optional
        A point near each polygon (one of its vertices): coordinates are taken relative to
        it, so that a patch far from the origin loses no precision.  Absolute coordinates
        when omitted.
    order : {0, 1, 2}
        The highest moment returned.

    Returns
    -------
    area : (n_cells,) float64
        Signed areas, positive for counter-clockwise polygons, units of a².
    centroid : (n_cells, 2) float64
        With ``order >= 1``: area centroids r_C = (1/A) ∫_C r dA, units of a (NaN for a
        polygon of zero area).
    shape : (n_cells, 2, 2) float64
        With ``order == 2``: area-normalised central second moments
        (1/A) ∫_C (r − r_C)⊗(r − r_C) dA, units of a², summed about r_C itself.
    """
    n = int(n_cells)
    p, q = x[tail], x[head]
    if origin is not None:
        p, q = p - origin[cell], q - origin[cell]
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = 0.5 * np.bincount(cell, weights=cross, minlength=n)
    if order == 0:
        return (area,)
    cx = np.bincount(cell, weights=(p[:, 0] + q[:, 0]) * cross, minlength=n)
    cy = np.bincount(cell, weights=(p[:, 1] + q[:, 1]) * cross, minlength=n)
    with np.errstate(divide="ignore", invalid="ignore"):
        centroid = np.stack([cx, cy], axis=1) / (6.0 * area)[:, None]
    if origin is not None:
        centroid += origin
    if order == 1:
        return area, centroid
    p, q = x[tail] - centroid[cell], x[head] - centroid[cell]
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    ixx = (p[:, 0] ** 2 + p[:, 0] * q[:, 0] + q[:, 0] ** 2) * cross / 12.0
    iyy = (p[:, 1] ** 2 + p[:, 1] * q[:, 1] + q[:, 1] ** 2) * cross / 12.0
    ixy = (p[:, 0] * q[:, 1] + 2 * p[:, 0] * p[:, 1] + 2 * q[:, 0] * q[:, 1]
           + q[:, 0] * p[:, 1]) * cross / 24.0
    central_area = 0.5 * np.bincount(cell, weights=cross, minlength=n)
    shape = np.empty((n, 2, 2))
    shape[:, 0, 0] = np.bincount(cell, weights=ixx, minlength=n)
    shape[:, 1, 1] = np.bincount(cell, weights=iyy, minlength=n)
    shape[:, 0, 1] = shape[:, 1, 0] = np.bincount(cell, weights=ixy, minlength=n)
    with np.errstate(divide="ignore", invalid="ignore"):
        shape /= central_area[:, None, None]
    return area, centroid, shape


def polygon_moments(x, cell_offsets, cell_vertices, order: int = 1):
    """Area moments of CSR cells, each taken relative to its first vertex.

    Parameters
    ----------
    x : (n_vertices, 2) float64
        Vertex positions, units of a.
    cell_offsets : (n_cells + 1,) int
        CSR offsets of each cell's vertices in ``cell_vertices``.
    cell_vertices : (n,) int
        Vertex indices of every cell, counter-clockwise.
    order : {0, 1, 2}
        The highest moment returned.

    Returns
    -------
    tuple
        ``(area,)``, ``(area, centroid)`` or ``(area, centroid, shape)`` as described in
        :func:`side_moments`.

    Raises
    ------
    ValueError
        If a cell has fewer than three vertices.

    Examples
    --------
    >>> x = np.array([[0., 0.], [2., 0.], [2., 1.], [0., 1.]])
    >>> area, centroid, shape = polygon_moments(x, [0, 4], [0, 1, 2, 3], order=2)
    >>> area.tolist(), centroid.tolist(), (12 * shape[0]).round(12).tolist()
    ([2.0], [[1.0, 0.5]], [[4.0, 0.0], [0.0, 1.0]])
    """
    x = np.asarray(x, dtype=np.float64)
    offsets = np.asarray(cell_offsets, dtype=np.int64)
    verts = np.asarray(cell_vertices, dtype=np.int64)
    cell, nxt = csr_sides(offsets)
    return side_moments(x, cell, verts, verts[nxt], len(offsets) - 1,
                        origin=x[verts[offsets[:-1]]], order=order)


def cell_areas(x, cell_offsets, cell_vertices) -> np.ndarray:
    """The ``area`` of :func:`polygon_moments`: (n_cells,) float64 signed areas, units of a²,
    positive for counter-clockwise cells."""
    return polygon_moments(x, cell_offsets, cell_vertices, order=0)[0]


def cell_centroids(x, cell_offsets, cell_vertices) -> np.ndarray:
    """The ``centroid`` of :func:`polygon_moments`: (n_cells, 2) float64 true (area-weighted)
    centroids r_C = (1/A) ∫_C r dA, units of a (NaN for a cell of zero area).

    Examples
    --------
    >>> x = np.array([[0., 0.], [2., 0.], [2., 1.], [0., 1.]])
    >>> cell_centroids(x, [0, 4], [0, 1, 2, 3]).tolist()
    [[1.0, 0.5]]
    """
    return polygon_moments(x, cell_offsets, cell_vertices)[1]


@dataclass(frozen=True)
class InclusionCells:
    """The four active cells of a hexagonal inclusion.

    Attributes
    ----------
    central : (int, int)
        The two cells sharing the central junction (ascending).
    ends : (int, int)
        The two cells at its ends (ascending).
    """

    central: tuple
    ends: tuple

    @property
    def shoulders(self) -> tuple:
        """The four shoulder pairs (central cell, end cell)."""
        return tuple((a, c) for a in self.central for c in self.ends)


def inclusion_cells(frame) -> InclusionCells | None:
    """Find the hexagonal inclusion's central pair and end cells in a frame (before any T1).

    Of the four active cells, the two that share the central junction each touch the three
    others; the two at its ends then touch two (SPEC §4).

    Parameters
    ----------
    frame : mapping
        With ``cell_type`` (C,) and ``edge_cells`` (E, 2).

    Returns
    -------
    InclusionCells or None
        None unless there are exactly four active cells, two of which touch the other three
        (the hexagonal scene).
    """
    cell_type = np.asarray(frame["cell_type"])
    active = np.flatnonzero(cell_type == CellType.ACTIVE)
    if len(active) != 4:
        return None
    ec = np.asarray(frame["edge_cells"], dtype=np.int64)
    both = np.isin(ec, active).all(axis=1)
    pairs = np.unique(np.sort(ec[both], axis=1), axis=0)   # two cells, one contact
    counts = np.bincount(pairs.ravel(), minlength=len(cell_type))[active]
    central = active[counts == 3]
    if len(central) != 2:
        return None
    return InclusionCells(tuple(int(c) for c in central),
                          tuple(int(c) for c in active[counts != 3]))
