"""The random patch of the paper's Figs. 6–7: a centroidal Voronoi tessellation (SPEC §4).

:func:`random_patch` places points at random (:func:`poisson_points`) and moves them until
each sits at the centroid of its Voronoi cell clipped to the box, then builds the
:class:`~t1taichi.mesh.Tissue` of those cells.  The cells, the CVT energy E and its
derivatives are :class:`~t1taichi.mesh.clipped_voronoi.ClippedVoronoi`; the Lloyd and
trust-region Newton solvers are in :mod:`t1taichi.mesh.cvt`.  docs/MESH.md says why and gives
the times.
"""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np
from scipy.spatial import cKDTree
from tqdm import tqdm

from t1taichi.config import CellType
from t1taichi.mesh import cvt
from t1taichi.mesh.clipped_voronoi import ClippedVoronoi
from t1taichi.mesh.cvt import A0_HEX, DEFAULT_MAX_ITER, lloyd, newton, tiled_start
from t1taichi.mesh.tissue import Tissue

__all__ = ["random_patch", "poisson_points"]

_METHODS = ("newton", "lloyd", "tiles")
_TILES_LLOYD = 10  # Lloyd steps over the whole box after the tiles (method="tiles")
_JAMMING = 0.6  # dart throwing stalls beyond about this many points per a² (RSA: 0.69)
_TILE_TOL = 1e-3  # tolerance of the tile solves (units of a)


# --- initial points -------------------------------------------------------------------------
def poisson_points(n: int, side: float, min_dist: float, rng) -> np.ndarray:
    """``n`` random points in [0, side]², no two closer than ``min_dist``.

    Vectorised dart throwing: batches of uniform candidates are filtered against each
    other (the first of each close pair is kept) and against the accepted points with
    KD-trees.

    Parameters
    ----------
    n : int
        Number of points.
    side : float
        Side of the square (same length unit as ``min_dist``).
    min_dist : float
        Smallest distance allowed between two points.
    rng : numpy.random.Generator
        Source of the candidates; the result is a deterministic function of its state.

    Returns
    -------
    (n, 2) float64
        The points, in order of acceptance.

    Raises
    ------
    ValueError
        If the points cannot be placed (no progress in 100 batches: the box is too small for
        ``n`` points that far apart).
    """
    pts = np.zeros((0, 2))
    stalled = 0
    while len(pts) < n and stalled < 100:
        cand = rng.random((max(64, 2 * (n - len(pts))), 2)) * side
        close = cKDTree(cand).query_pairs(min_dist, output_type="ndarray")
        keep = np.ones(len(cand), bool)
        keep[close[:, 1]] = False
        cand = cand[keep]
        if len(pts):
            d, _ = cKDTree(pts).query(cand)
            cand = cand[d >= min_dist]
        stalled = 0 if len(cand) else stalled + 1
        pts = np.vstack([pts, cand[: n - len(pts)]])
    if len(pts) < n:
        raise ValueError(f"could not place {n} points at least {min_dist} apart in a "
                         f"{side:.4g} x {side:.4g} box (placed {len(pts)})")
    return pts



# --- the tissue -----------------------------------------------------------------------------
def _tissue(cells, side, m_init):
    """The tissue of the cells: wall-touching cells passive, the others active, vertices on
    the left (x = 0) and right (x = L) walls pulled −1 and +1."""
    x, offsets, verts = cells.polygons(merge_tol=1e-9 * side)
    on_wall = (x[:, 0] == 0.0) | (x[:, 0] == side) | (x[:, 1] == 0.0) | (x[:, 1] == side)
    n = len(offsets) - 1
    face = np.repeat(np.arange(n), np.diff(offsets))
    ctype = np.full(n, CellType.ACTIVE, np.int8)
    ctype[np.unique(face[on_wall[verts]])] = CellType.PASSIVE
    pull = np.zeros(len(x), np.int8)
    pull[x[:, 0] == 0.0] = -1
    pull[x[:, 0] == side] = 1
    return Tissue.from_polygons(x, (offsets, verts), cell_type=ctype, vertex_pull=pull,
                                m_init=m_init)


def _check_args(n_cells, a, box, tol, max_iter, method):
    def number(v):
        return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)

    if not (isinstance(n_cells, (int, np.integer)) and not isinstance(n_cells, bool)
            and n_cells >= 4):
        raise ValueError(f"n_cells = {n_cells!r}: expected an integer >= 4")
    if not (number(a) and math.isfinite(a) and a > 0):
        raise ValueError(f"a = {a!r}: expected a positive length")
    if box is not None and not (number(box) and math.isfinite(box) and box > 0):
        raise ValueError(f"box = {box!r}: expected a positive side length or None")
    if not (number(tol) and math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol = {tol!r}: expected a positive number (units of a)")
    if max_iter is not None and not (isinstance(max_iter, (int, np.integer))
                                     and not isinstance(max_iter, bool) and max_iter >= 0):
        raise ValueError(f"max_iter = {max_iter!r}: expected a non-negative integer or None")
    if method not in _METHODS:
        raise ValueError(f"method = {method!r}: expected one of {_METHODS}")


def random_patch(n_cells: int = 600, seed: int = 0, a: float = 1.0, box: float | None = None,
                 tol: float = 5e-5, max_iter: int | None = None, m_init: float = 0.5,
                 progress: bool = False, method: str = "newton", workers: int = 1) -> Tissue:
    """A centroidal Voronoi patch of ``n_cells`` cells in a square box (SPEC §4).

    ``n_cells`` points are placed at random, no two closer than ``a``, in the box [0, L]²,
    L = sqrt(n_cells · A0) with the mean cell area A0 = 3√3/2 a² (L ≈ 39.5 a for 600 cells)
    unless ``box`` gives L.  They are then moved until every point is within ``tol · a`` of
    the centroid of its Voronoi cell clipped to the box (the walls are Voronoi boundaries:
    points near them are mirrored across).  Cells touching a wall are passive, the others
    active; vertices on the left (x = 0) and right (x = L) walls, box corners included, are
    pulled (−1 and +1).

    Parameters
    ----------
    n_cells : int
        Number of cells, at least 4.
    seed : int
        Seed of the random placement; the result is a deterministic function of the
        arguments.
    a : float
        Smallest distance between the initial points: the length unit.
    box : float, optional
        Side L of the box, same unit as ``a``; default sqrt(n_cells · 3√3/2) · a.
    tol : float
        Convergence: no point further than ``tol · a`` from its centroid.
    max_iter : int, optional
        Most iterations over the whole box: Lloyd steps, or for ``method="newton"`` the
        Lloyd warm-up steps plus the Newton steps (kept or refused; the solves of the tiles
        of a large patch come on top).  Default 5 000 for Newton, 20 000 for Lloyd, 10 for
        "tiles".
    m_init : float
        Initial myosin on every half-edge of a cell.
    progress : bool
        Show a progress bar (iterations, largest shift) on standard error.
    method : {"newton", "lloyd"}
        "newton" (default): for 3200 cells or more, tiles of about 800 cells made CVTs one
        by one first; then 10 Lloyd steps, trust-region Newton steps on the CVT energy and
        full Newton steps with a sparse direct solve near the end (:mod:`t1taichi.mesh.cvt`;
        docs/MESH.md gives times: under a second for 600 cells, about 20 minutes for 10⁵).
        "lloyd": plain Lloyd iterations, as in the paper (about 2500 steps for 600 cells).
        Both stop at the same criterion; from the same start they generally end in different
        tessellations (the energy has many local minima).
        "tiles": for very large patches, minutes instead of hours, a looser tessellation:
        each tile made a CVT to ``tol``, then ``max_iter`` Lloyd steps over the whole box to
        relax the seams, and no global criterion (``lloyd_shift`` says how far it is; at
        10⁵ cells with tol 1e-2: largest shift ≈ 0.04 a, 99 % of the cells within 0.013 a,
        83 % hexagons against 87 % for "newton", docs/MESH.md).  Below 3200 cells, the same
        as "newton".
    workers : int
        Processes solving the tiles of a large patch ("newton" and "tiles"); the result does
        not depend on it.  They are started by ``multiprocessing``'s "spawn", which imports
        the calling script again: a script that passes ``workers > 1`` must call this under
        ``if __name__ == "__main__":``.

    Returns
    -------
    Tissue
        Cell i is the cell of point i.  Extra attributes: ``lloyd_iterations`` (iterations
        over the whole box, as counted by ``max_iter``), ``lloyd_shift`` (final largest
        point–centroid distance, same unit as ``a``), ``cvt_points`` ((n_cells, 2) float64,
        the generators).

    Raises
    ------
    ValueError
        For bad arguments, or a box too small to place the points ``a`` apart.

    Warns
    -----
    RuntimeWarning
        If ``max_iter`` stops the iteration (or Newton stalls at round-off) before ``tol``
        is met; the tissue is then the Voronoi patch of the last points.

    Examples
    --------
    >>> t = random_patch(60, seed=1)
    >>> t.n_cells, round(float(t.cell_areas().mean()), 6), t.lloyd_shift < 5e-5
    (60, 2.598076, True)
    """
    _check_args(n_cells, a, box, tol, max_iter, method)
    if not (isinstance(workers, (int, np.integer)) and not isinstance(workers, bool)
            and workers >= 1):
        raise ValueError(f"workers = {workers!r}: expected a positive integer")
    n = int(n_cells)
    side = float(box) if box is not None else math.sqrt(n * A0_HEX) * a
    if n / side ** 2 > _JAMMING / a ** 2:
        raise ValueError(f"box = {side:.4g}: too small for {n} points at least a = {a:g} "
                         f"apart (need a side of at least {math.sqrt(n / _JAMMING) * a:.4g})")
    if method == "tiles" and n < 4 * cvt.TILE_CELLS:
        method = "newton"  # one tile: the whole box
    limit = ((_TILES_LLOYD if method == "tiles" else DEFAULT_MAX_ITER[method])
             if max_iter is None else int(max_iter))
    pts = poisson_points(n, side, a, np.random.default_rng(seed))
    with tqdm(desc=f"random_patch ({method})", unit="step", file=sys.stderr,
              disable=not progress) as bar:
        if method == "newton":
            start = tiled_start(pts, side, max(tol, _TILE_TOL) * a, bar, workers)
            cells, iterations, _ = newton(start, side, tol * a, limit, bar)
        elif method == "tiles":
            start = tiled_start(pts, side, tol * a, bar, workers)
            cells, iterations, _ = lloyd(start, side, 0.0, limit, bar)
        else:
            cells, iterations, _ = lloyd(pts, side, tol * a, limit, bar)
    cells = ClippedVoronoi(cells.pts, side)  # the final cells from a fresh triangulation
    shift = cells.shift
    converged = shift <= tol * a
    if not converged and method != "tiles":
        warnings.warn(f"random_patch: {method} stopped after {iterations} iterations with a "
                      f"largest point-centroid distance of {shift / a:.2g} a > tol = {tol:g} a "
                      "(raise max_iter or tol)", RuntimeWarning, stacklevel=2)
    tissue = _tissue(cells, side, m_init)
    tissue.lloyd_iterations = iterations
    tissue.lloyd_shift = shift
    tissue.cvt_points = cells.pts.copy()
    return tissue
