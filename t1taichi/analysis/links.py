"""Cell–cell links of one frame (paper §S1.3, Graner et al. 2008).

A *link* joins the centroids of two neighbouring cells.  Links are identified by their
unordered cell pair, stored as ``(lo, hi)`` with ``lo < hi``, and oriented from ``lo`` to
``hi``: ``ℓ = r_hi − r_lo``.  Cell indices are stable over a run, so the same pair gives the
same orientation in every frame, which is what the velocity tensor C (which pairs ℓ with its
change Δℓ) needs.  Vertex and junction indices are *not* stable and are never used to match
frames.  The centroids are :func:`t1taichi.frame.cell_centroids` (re-exported here with
:func:`~t1taichi.frame.cell_areas`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t1taichi.frame import cell_areas, cell_centroids

__all__ = ["LinkSet", "cell_areas", "cell_centroids", "links_of_frame", "neighbour_pairs",
           "pair_keys"]


def neighbour_pairs(edge_cells, mask=None) -> np.ndarray:
    """The unordered pairs of cells that share at least one junction.

    Parameters
    ----------
    edge_cells : (n_edges, 2) int
        The two cells of each junction (−1 for the outside).
    mask : (n_cells,) bool, optional
        Keep only pairs whose two cells are both in the mask (a region).

    Returns
    -------
    (n_links, 2) int64
        Pairs ``(lo, hi)`` with ``lo < hi``, sorted, each once (two cells that share two
        junctions still make one link).
    """
    ec = np.asarray(edge_cells, dtype=np.int64).reshape(-1, 2)
    ec = ec[(ec >= 0).all(axis=1)]
    ec = np.sort(ec, axis=1)
    ec = ec[ec[:, 0] != ec[:, 1]]
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        ec = ec[mask[ec[:, 0]] & mask[ec[:, 1]]]
    if not len(ec):
        return np.zeros((0, 2), np.int64)
    base = np.int64(ec[:, 1].max() + 1)
    keys = np.unique(ec[:, 0] * base + ec[:, 1])        # 1-D unique: sorted by (lo, hi)
    return np.stack([keys // base, keys % base], axis=1)


def pair_keys(pairs, n_cells: int) -> np.ndarray:
    """One int64 per ``(lo, hi)`` pair, ``lo · n_cells + hi``: sorting keys sorts pairs."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return pairs[:, 0] * np.int64(n_cells) + pairs[:, 1]


@dataclass(frozen=True)
class LinkSet:
    """The links of one frame inside a region.

    Attributes
    ----------
    t : float
        Time of the frame, units of t*.
    pairs : (n_links, 2) int64
        Cell pairs ``(lo, hi)``, ``lo < hi``, in ascending order of :attr:`keys`.
    keys : (n_links,) int64
        :func:`pair_keys` of ``pairs`` (sorted, unique).
    vectors : (n_links, 2) float64
        ``ℓ = r_hi − r_lo`` between the cells' centroids, units of a.
    n_cells : int
        Number of cells of the tissue (the key base).
    """

    t: float
    pairs: np.ndarray
    keys: np.ndarray
    vectors: np.ndarray
    n_cells: int

    def __len__(self) -> int:
        return len(self.keys)


def links_of_frame(frame, mask=None, centroids=None) -> LinkSet:
    """The links of a frame, restricted to a region.

    Parameters
    ----------
    frame : dict
        A trajectory frame (``x``, ``cell_offsets``, ``cell_vertices``, ``edge_cells``, ``t``).
    mask : (n_cells,) bool, optional
        The region (a link counts when both its cells are in it); all cells when omitted.
    centroids : (n_cells, 2) float64, optional
        Precomputed :func:`cell_centroids` of the frame.

    Returns
    -------
    LinkSet
    """
    n_cells = len(frame["cell_offsets"]) - 1
    if centroids is None:
        centroids = cell_centroids(frame["x"], frame["cell_offsets"], frame["cell_vertices"])
    pairs = neighbour_pairs(frame["edge_cells"], mask)
    vectors = centroids[pairs[:, 1]] - centroids[pairs[:, 0]]
    return LinkSet(float(frame["t"]), pairs, pair_keys(pairs, n_cells), vectors, n_cells)
