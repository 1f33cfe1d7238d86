"""Element numbering for memory locality (docs/MESH.md "Numbering").

The step's loops run over cells, junctions and vertices in index order and read their
neighbours' fields; when neighbours in space are far apart in memory (a random patch numbers
its cells in the random order of its seed points), a large patch misses the cache on almost
every read.  :func:`spatial_order` renumbers a mesh along a Hilbert curve instead: cells by
the curve index of their centroids, then vertices and junctions in the order the cells first
use them, so neighbours in space are neighbours in memory.  :func:`renumber` applies any
numbering.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from t1taichi.mesh.tissue import MeshError, Tissue

__all__ = ["Renumbering", "hilbert_index", "renumber", "spatial_order"]


class Renumbering(NamedTuple):
    """A numbering of a mesh's elements: the old index of each new element.

    Attributes
    ----------
    cells : (C,) int64
        ``cells[i]`` is the old index of new cell ``i``.
    vertices : (V,) int64
        The old index of each new vertex.
    junctions : (E,) int64
        The old index of each new junction (its half-edges ``2e, 2e + 1`` keep their sides).
    """

    cells: np.ndarray
    vertices: np.ndarray
    junctions: np.ndarray

    def new_cells(self, old) -> np.ndarray:
        """The new index of each of the cells ``old`` (int array-like, old indices)."""
        inverse = np.empty(len(self.cells), np.int64)
        inverse[self.cells] = np.arange(len(self.cells))
        return inverse[np.asarray(old, np.int64)]

    def half_edges(self) -> np.ndarray:
        """(2E,) int64: the old index of each new half-edge."""
        return np.stack([2 * self.junctions, 2 * self.junctions + 1], axis=1).ravel()


def hilbert_index(points, bits: int = 16) -> np.ndarray:
    """Position of each point along a Hilbert curve through the points' bounding box.

    Parameters
    ----------
    points : (n, 2) float
        Positions (any unit).
    bits : int
        The curve's order: the box is cut into 2^bits × 2^bits squares (1 to 31).

    Returns
    -------
    (n,) int64
        Curve index of each point's square; sorting by it visits neighbouring squares one
        after another.
    """
    pts = np.asarray(points, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must be (n, 2), got shape {pts.shape}")
    if not 1 <= bits <= 31:
        raise ValueError(f"bits must be 1 to 31, got {bits}")
    side = np.int64(1) << bits
    if len(pts) == 0:
        return np.zeros(0, np.int64)
    lo = pts.min(axis=0)
    span = max(float((pts.max(axis=0) - lo).max()), np.finfo(float).tiny)
    q = np.minimum(((pts - lo) / span * side).astype(np.int64), side - 1)
    x, y = q[:, 0].copy(), q[:, 1].copy()
    d = np.zeros(len(pts), np.int64)
    s = side >> 1
    while s > 0:
        rx = (x & s) > 0
        ry = (y & s) > 0
        d += s * s * ((3 * rx.astype(np.int64)) ^ ry.astype(np.int64))
        # rotate the quadrant so that the curve's sub-squares are entered the same way
        flip = ~ry & rx
        x = np.where(flip, side - 1 - x, x)
        y = np.where(flip, side - 1 - y, y)
        swap = ~ry
        x, y = np.where(swap, y, x), np.where(swap, x, y)
        s >>= 1
    return d


def renumber(tissue: Tissue, order: Renumbering) -> Tissue:
    """The same mesh with its elements renumbered.

    Parameters
    ----------
    tissue : Tissue
        The mesh (not changed).
    order : Renumbering
        The old index of each new cell, vertex and junction; each a permutation.

    Returns
    -------
    Tissue
        A new mesh, equal to ``tissue`` up to the numbering.

    Raises
    ------
    MeshError
        If a part of ``order`` is not a permutation of its elements.
    """
    parts = {"cells": tissue.n_cells, "vertices": tissue.n_vertices,
             "junctions": tissue.n_edges}
    inverse = {}
    for name, n in parts.items():
        old = np.asarray(getattr(order, name), np.int64)
        if old.shape != (n,) or not np.array_equal(np.sort(old), np.arange(n)):
            raise MeshError(f"renumber: {name} must be a permutation of 0..{n - 1} "
                            f"(got shape {old.shape})")
        inv = np.empty(n, np.int64)
        inv[old] = np.arange(n)
        inverse[name] = inv
    cells, vertices = np.asarray(order.cells), np.asarray(order.vertices)
    hold = order.half_edges()
    ih = np.empty_like(hold)
    ih[hold] = np.arange(len(hold))
    face = tissue.he_face[hold]
    face = np.where(face >= 0, inverse["cells"][np.maximum(face, 0)], -1)
    return Tissue(tissue.x[vertices], inverse["vertices"][tissue.he_origin[hold]], face,
                  ih[tissue.he_next[hold]], ih[tissue.cell_he[cells]], tissue.cell_type[cells],
                  tissue.vertex_pull[vertices], tissue.l0[np.asarray(order.junctions)],
                  tissue.myosin[hold])


def spatial_order(tissue: Tissue, bits: int = 16) -> tuple[Tissue, Renumbering]:
    """The mesh renumbered for locality: cells along a Hilbert curve, the rest by first use.

    Cells are sorted by the Hilbert index (:func:`hilbert_index`) of their centroids; vertices
    and junctions are then numbered in the order they first appear walking each cell's
    half-edges counter-clockwise from ``cell_he``, cell after cell.  A deterministic function
    of the mesh.

    Parameters
    ----------
    tissue : Tissue
        The mesh (not changed).
    bits : int
        Order of the Hilbert curve (2^bits squares a side; 16 resolves 10⁸ cells).

    Returns
    -------
    (Tissue, Renumbering)
        The renumbered mesh and the old index of each of its elements.

    Examples
    --------
    >>> from t1taichi.mesh import random_patch
    >>> t = random_patch(60, seed=1)
    >>> s, order = spatial_order(t)
    >>> bool(np.allclose(s.cell_areas(), t.cell_areas()[order.cells]))
    True
    """
    cells = np.argsort(hilbert_index(tissue.cell_centroids(), bits), kind="stable")
    walk = tissue.cell_hedges()[cells].ravel()
    walk = walk[walk >= 0].astype(np.int64)
    vertices = _first_use(tissue.he_origin[walk], tissue.n_vertices, "vertex")
    junctions = _first_use(walk >> 1, tissue.n_edges, "junction")
    order = Renumbering(cells.astype(np.int64), vertices, junctions)
    return renumber(tissue, order), order


def _first_use(seq, n, what):
    """The distinct values of ``seq`` in the order of their first appearance."""
    values, first = np.unique(seq, return_index=True)
    if len(values) != n:
        raise MeshError(f"spatial_order: {n - len(values)} {what}(s) belong to no cell")
    return values[np.argsort(first)].astype(np.int64)
