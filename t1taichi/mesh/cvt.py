"""Solvers that make points a centroidal Voronoi tessellation (CVT) of their box.

A centroidal tessellation is a stationary point of the CVT energy E of
:class:`~t1taichi.mesh.clipped_voronoi.ClippedVoronoi`.  :func:`lloyd` is the paper's Lloyd
iteration (each point to its centroid), which converges slowly.
:func:`newton` minimises E by a trust-region Newton method: a truncated conjugate-
gradient solve of the Newton system (Steihaug), which follows directions of negative
curvature (the energy of a random start is far from convex) and needs only Hessian-vector
products; once a step shows the model is good and the Hessian positive definite, full
Newton steps are taken with a sparse LU factorisation, which converge quadratically.  Large
patches start from tiles made CVTs one by one (:func:`tiled_start`).  docs/MESH.md says why
and gives the times.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy.sparse.linalg import splu

from t1taichi.mesh.clipped_voronoi import ClippedVoronoi
from t1taichi.mesh.tissue import MeshError

__all__ = ["A0_HEX", "DEFAULT_MAX_ITER", "TILE_CELLS", "lloyd", "newton", "tiled_start"]

A0_HEX = 1.5 * math.sqrt(3.0)  # area of a regular hexagon of side 1: the mean cell area / a²
DEFAULT_MAX_ITER = {"newton": 5_000, "lloyd": 20_000}
_N_LLOYD_WARMUP = 10  # Lloyd steps before Newton: cheap, and they untangle the random start
TILE_CELLS = 800  # points per tile of the tiled start (method="newton", large patches)


def _trial(cells, step, margin):
    """The cells of the moved points, or None if a point would leave the box (or come
    within ``margin`` of a wall) or two points would merge."""
    q = cells.pts + step.reshape(-1, 2)
    if not np.all((q > margin) & (q < cells.side - margin)):
        return None
    try:
        return ClippedVoronoi(q, cells.side, previous=cells)
    except MeshError:
        return None


def lloyd(pts, side, tol, max_iter, bar):
    """Lloyd's iteration (each point to its centroid) until the largest move is ≤ ``tol``.

    Returns the cells of the last points, the number of steps taken and whether it
    converged.
    """
    cells = ClippedVoronoi(pts, side)
    it = 0
    while cells.shift > tol and it < max_iter:
        it += 1
        cells = ClippedVoronoi(cells.centroids, side, previous=cells)
        bar.update(1)
        bar.set_postfix(shift=f"{cells.shift:.2e}", refresh=False)
    return cells, it, cells.shift <= tol


def _steihaug(hess, g, radius, max_cg):
    """Approximate minimiser of g·z + ½ zᵀHz over |z| ≤ radius by conjugate gradients
    (Steihaug–Toint): stops at the boundary, along a direction of negative curvature, or
    when the residual is below min(½, |g|^½)·|g|.  Returns (z, 'interior' or 'boundary').
    """
    z = np.zeros_like(g)
    r = g.copy()
    d = -r
    rr = r @ r
    if rr == 0.0:
        return z, "interior"
    stop = min(0.5, rr ** 0.25) * math.sqrt(rr)
    for _ in range(max_cg):
        hd = hess @ d
        dhd = d @ hd
        if dhd > 0.0:
            alpha = rr / dhd
            z_new = z + alpha * d
            if z_new @ z_new < radius * radius:
                r = r + alpha * hd
                rr_new = r @ r
                z = z_new
                if math.sqrt(rr_new) < stop:
                    return z, "interior"
                d = -r + (rr_new / rr) * d
                rr = rr_new
                continue
        # negative curvature or leaving the region: go along d to the boundary
        dd, zd = d @ d, z @ d
        tau = (-zd + math.sqrt(zd * zd + dd * (radius * radius - z @ z))) / dd
        return z + tau * d, "boundary"
    return z, "interior"


def _newton_step(cells):
    """Full Newton step −H⁻¹∇E by sparse LU, or None if H is not positive definite.

    Symmetric pivoting on the diagonal makes U's diagonal the D of an LDLᵀ factorisation,
    so by Sylvester's law of inertia a non-positive pivot means H is not positive definite.
    """
    try:
        lu = splu(cells.hessian().tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                  options={"SymmetricMode": True})
    except RuntimeError:  # exactly singular
        return None
    if not np.array_equal(lu.perm_r, lu.perm_c) or np.any(lu.U.diagonal() <= 0.0):
        return None
    step = lu.solve(-cells.gradient())
    return step if np.all(np.isfinite(step)) else None


def _better(trial, cells, predicted):
    """Acceptance of a step: E falls by at least 15 % of the model's prediction, or, where
    the prediction is below E's round-off, E does not rise beyond it and the largest shift
    falls."""
    if trial is None:
        return False
    noise = 1e-12 * cells.energy
    if predicted > noise:
        return cells.energy - trial.energy > 0.15 * predicted
    return trial.energy - cells.energy <= noise and trial.shift < cells.shift


def tiled_start(pts, side, tol, bar, workers: int = 1):
    """Points of a large patch relaxed tile by tile: the box is cut into k × k square tiles
    of about ``TILE_CELLS`` points, and each tile's points are made a CVT of their tile
    (its sides as walls) to ``tol``.  Solving many small problems is much cheaper than the
    cascade of rearrangements a random start goes through in one large one; what is left
    for the whole box is mostly the seams.  The tiles are independent: ``workers`` > 1
    solves them in that many processes (the same points).  Returns the points, or ``pts``
    when k < 2.
    """
    k = math.isqrt(len(pts) // TILE_CELLS)
    if k < 2:
        return pts
    w = side / k
    ij = np.minimum((pts // w).astype(np.int64), k - 1)
    tile = ij[:, 0] * k + ij[:, 1]
    sels = [np.flatnonzero(tile == t) for t in range(k * k)]
    origins = [w * np.array([t // k, t % k], np.float64) for t in range(k * k)]
    jobs = [(np.clip(pts[sel] - o, 1e-6 * w, (1.0 - 1e-6) * w), w, tol)
            for sel, o in zip(sels, origins, strict=True)]
    out = pts.copy()
    pool = (ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) if workers > 1
            else contextlib.nullcontext())
    with pool:
        solved = (pool.map(_tile, jobs, chunksize=max(1, len(jobs) // (8 * workers)))
                  if workers > 1 else map(_tile, jobs))
        for t, local in enumerate(solved):
            bar.set_postfix(tile=f"{t + 1}/{k * k}")
            out[sels[t]] = local + origins[t]
    return out


def _tile(job):
    """One tile of :func:`tiled_start`: its points (tile coordinates) made a CVT of it."""
    local, w, tol = job
    cells, _, _ = newton(local, w, tol, DEFAULT_MAX_ITER["newton"], _NO_BAR)
    return cells.pts


class _NoBar:
    """Stands in for a tqdm bar where no progress is shown."""

    def update(self, n):
        pass

    def set_postfix(self, **kwargs):
        pass


_NO_BAR = _NoBar()


def newton(pts, side, tol, max_iter, bar):
    """Lloyd warm-up, then trust-region Newton steps, then full Newton steps.

    Trust region (Nocedal & Wright, Alg. 4.1 with Steihaug's CG, Alg. 7.2): the radius
    (Euclidean norm of the whole step, units of a) is set to half the step when the energy
    falls by less than a quarter of the model's prediction and doubled when the step reached the
    boundary and the model was good (ratio > ¾).  After a good interior step, a full
    Newton step by sparse LU is tried (kept only if H is positive definite and E falls as
    predicted); a failed try doubles the number of trust-region steps before the next.
    Returns like :func:`lloyd`.
    """
    n = len(pts)
    cells, it, done = lloyd(pts, side, tol, min(_N_LLOYD_WARMUP, max_iter), bar)
    radius = 0.1 * math.sqrt(n) * side / math.sqrt(n * A0_HEX)
    margin = 1e-9 * side
    direct, next_direct, wait = False, 0, 4
    hess, hess_of = None, None
    while not done and it < max_iter:
        it += 1
        g = cells.gradient()
        if direct and it >= next_direct:
            step = _newton_step(cells)
            trial = None if step is None else _trial(cells, step, margin)
            predicted = 0.5 * float(-g @ step) if step is not None else 0.0
            if _better(trial, cells, predicted):
                cells = trial
                radius = max(radius, 2.0 * math.sqrt(step @ step))
            else:
                direct, next_direct, wait = False, it + wait, 2 * wait
            kind = "newton"
        else:
            if hess_of is not cells:  # a refused step leaves the cells, and H, as they were
                hess, hess_of = cells.hessian(), cells
            step, where = _steihaug(hess, g, radius, max_cg=100)
            predicted = -float(g @ step + 0.5 * step @ (hess @ step))
            trial = _trial(cells, step, margin)
            ratio = ((cells.energy - trial.energy) / predicted
                     if trial is not None and predicted > 1e-12 * cells.energy
                     else (1.0 if trial is not None else -1.0))
            if ratio < 0.25:
                radius = 0.5 * math.sqrt(step @ step)
            elif ratio > 0.75 and where == "boundary":
                radius *= 2.0
            if _better(trial, cells, predicted):
                cells = trial
                direct = ratio > 0.75 and where == "interior"
            kind = "trust"
        done = cells.shift <= tol
        bar.update(1)
        bar.set_postfix(shift=f"{cells.shift:.2e}", step=kind, radius=f"{radius:.1e}",
                        refresh=False)
        if radius < 1e-14 * side:  # no step is accepted any more: round-off floor
            break
    return cells, it, done

