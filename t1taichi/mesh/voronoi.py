"""The random patch of the paper's Figs. 6–7: a centroidal Voronoi tessellation (SPEC §4)."""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.spatial import Voronoi, cKDTree

from t1taichi.mesh.tissue import ACTIVE, PASSIVE, Tissue

__all__ = ["random_patch", "poisson_points"]


def poisson_points(n: int, side: float, min_dist: float, rng) -> np.ndarray:
    """n points in a square of side ``side``, no two closer than ``min_dist`` (vectorised
    dart throwing: candidate batches filtered against a KD-tree)."""
    pts = np.zeros((0, 2))
    for _ in range(10_000):
        if len(pts) >= n:
            break
        cand = rng.random((max(64, 2 * (n - len(pts))), 2)) * side
        # drop candidates too close to each other (keep the first of each close pair)
        tc = cKDTree(cand)
        close = tc.query_pairs(min_dist, output_type="ndarray")
        keep = np.ones(len(cand), bool)
        keep[close[:, 1]] = False
        cand = cand[keep]
        if len(pts):
            d, _ = cKDTree(pts).query(cand)
            cand = cand[d >= min_dist]
        pts = np.vstack([pts, cand[: n - len(pts)]])
    if len(pts) < n:
        raise ValueError(f"could not place {n} points at least {min_dist} apart in a "
                         f"{side} x {side} box")
    return pts


def _mirrored(p, side, margin):
    """p and its mirror images across the four walls, for points within ``margin`` of a wall
    (enough for every cell touching a wall to have the wall as a Voronoi boundary)."""
    parts = [p]
    for d, (lo, hi) in ((0, (p[:, 0] < margin, p[:, 0] > side - margin)),
                        (1, (p[:, 1] < margin, p[:, 1] > side - margin))):
        for mask, wall in ((lo, 0.0), (hi, side)):
            q = p[mask].copy()
            q[:, d] = 2 * wall - q[:, d]
            parts.append(q)
    return np.vstack(parts)


def _cells(p, side, margin=6.0):
    """Voronoi cells of p clipped to the box: (vertices, CSR offsets, CSR indices)."""
    vor = Voronoi(_mirrored(p, side, margin))
    regions = [vor.regions[vor.point_region[i]] for i in range(len(p))]
    lens = np.array([len(r) for r in regions])
    offsets = np.concatenate([[0], np.cumsum(lens)])
    idx = np.concatenate([np.asarray(r) for r in regions])
    return vor.vertices, offsets, idx


def _centroids(verts, offsets, idx, seeds):
    """Polygon centroids of convex cells (vertices sorted by angle around their seed)."""
    n = len(offsets) - 1
    face = np.repeat(np.arange(n), np.diff(offsets))
    pv = verts[idx]
    ang = np.arctan2(pv[:, 1] - seeds[face, 1], pv[:, 0] - seeds[face, 0])
    order = np.lexsort((ang, face))
    idx = idx[order]
    pv = verts[idx]
    nxt = np.arange(len(idx)) + 1
    nxt[offsets[1:] - 1] = offsets[:-1]
    q = pv[nxt]
    cross = pv[:, 0] * q[:, 1] - pv[:, 1] * q[:, 0]
    a = 0.5 * np.bincount(face, cross, minlength=n)
    cx = np.bincount(face, (pv[:, 0] + q[:, 0]) * cross, minlength=n) / (6 * a)
    cy = np.bincount(face, (pv[:, 1] + q[:, 1]) * cross, minlength=n) / (6 * a)
    return np.stack([cx, cy], axis=1), idx


def random_patch(n_cells: int = 600, seed: int = 0, a: float = 1.0, box: float | None = None,
                 tol: float = 5e-5, max_iter: int = 20_000, m_init: float = 0.5,
                 progress: bool = False) -> Tissue:
    """A centroidal Voronoi patch of ``n_cells`` cells in a square box (SPEC §4).

    Points are placed at random, no two closer than ``a``, in a box of side
    L = sqrt(n_cells · A0) (mean cell area A0 = 3√3/2 a²; L ≈ 39.5 a for 600 cells) unless
    ``box`` is given; Lloyd iterations move each point to its clipped cell's centroid until
    none moves more than ``tol · a`` (or ``max_iter``).  The walls are Voronoi boundaries
    (points are mirrored across them).  Cells touching a wall are passive, the others active;
    vertices on the left/right walls are pulled (−1/+1).  Plain Lloyd converges slowly
    (≈ 2500 iterations, tens of seconds, for 600 cells at tol = 5e-5); a ``RuntimeWarning``
    says so when ``max_iter`` stops it first.  The tissue records ``lloyd_iterations`` and
    ``lloyd_shift`` (the last largest move, a).

    Examples
    --------
    >>> t = random_patch(60, seed=1)
    >>> t.n_cells
    60
    """
    rng = np.random.default_rng(seed)
    side = float(box) if box is not None else math.sqrt(n_cells * 1.5 * math.sqrt(3)) * a
    p = poisson_points(n_cells, side, a, rng)
    iterations, shift = 0, np.inf
    for it in range(1, max_iter + 1):
        iterations = it
        verts, offsets, idx = _cells(p, side)
        c, _ = _centroids(verts, offsets, idx, p)
        shift = np.hypot(*(c - p).T).max()
        p = c
        if shift < tol * a:
            break
    converged = shift < tol * a
    if not converged:
        warnings.warn(f"random_patch: Lloyd stopped after {max_iter} iterations with a largest "
                      f"centroid move of {shift:.2g} a > tol = {tol:g} a (raise max_iter or "
                      "tol)", RuntimeWarning, stacklevel=2)
    verts, offsets, idx = _cells(p, side)
    _, idx = _centroids(verts, offsets, idx, p)
    # merge Voronoi vertices that coincide (round-off), snap to the walls, drop repeats
    key = np.round(verts / (1e-7 * a)).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.ravel()
    x = verts[first].copy()
    for d in (0, 1):
        x[np.abs(x[:, d]) < 1e-7 * a, d] = 0.0
        x[np.abs(x[:, d] - side) < 1e-7 * a, d] = side
    cells = []
    for c in range(len(offsets) - 1):
        cyc = inv[idx[offsets[c]:offsets[c + 1]]]
        keep = np.concatenate([[True], cyc[1:] != cyc[:-1]])
        cyc = cyc[keep]
        if cyc[0] == cyc[-1] and len(cyc) > 1:
            cyc = cyc[:-1]
        cells.append(cyc)
    used = np.unique(np.concatenate(cells))
    remap = -np.ones(len(x), np.int64)
    remap[used] = np.arange(len(used))
    x = x[used]
    cells = [remap[c] for c in cells]
    on_wall = (x[:, 0] == 0) | (x[:, 0] == side) | (x[:, 1] == 0) | (x[:, 1] == side)
    ctype = np.array([PASSIVE if on_wall[c].any() else ACTIVE for c in cells], np.int8)
    pull = np.zeros(len(x), np.int8)
    pull[x[:, 0] == 0] = -1
    pull[x[:, 0] == side] = 1
    t = Tissue.from_polygons(x, cells, cell_type=ctype, vertex_pull=pull, m_init=m_init)
    t.lloyd_iterations = iterations
    t.lloyd_shift = float(shift)
    return t
