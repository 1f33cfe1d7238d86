"""Scene builders (SPEC §4): the hexagonal inclusion, the random CVT patch, custom polygons.

The random patch is a centroidal Voronoi tessellation (CVT) of a square box.  Its Voronoi
cells come from one Delaunay triangulation of the points plus their mirror images across
the walls (so the walls are exact Voronoi boundaries); areas, centroids, the CVT energy
E = Σ_i ∫_{V_i} |x − p_i|² dx, its gradient 2 m_i (p_i − c_i) and its sparse Hessian are sums
over the Delaunay edges, all in numpy without loops over cells.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import scipy.sparse as sp
from scipy.optimize import minimize
from scipy.spatial import Delaunay, cKDTree

from t1taichi.mesh.errors import MeshError
from t1taichi.mesh.halfedge import ACTIVE, BUFFER, PASSIVE, Tissue

__all__ = ["central_pair", "hex_special_junctions", "hexagonal_patch", "patch_from_polygons",
           "random_patch"]

patch_from_polygons = Tissue.from_polygons

A0_HEX = 1.5 * math.sqrt(3.0)  # area of a regular hexagon of side 1
_LLOYD_MAX_CELLS = 0           # "auto": plain Lloyd up to here, trust-region Newton above
_TILE_CELLS = 800              # cells per tile of the tiled Newton solver
import os
N_SWEEPS=int(os.environ.get('NSW','2'))


# --- the hexagonal inclusion ----------------------------------------------------------------
def hexagonal_patch(n_columns: int = 15, n_rows: int = 11, a: float = 1.0,
                    m_init: float = 0.5) -> Tissue:
    """Columns of flat-topped regular hexagons with the inclusion of the paper's Figs. 2-5.

    Even columns (counting from 0 on the left) hold ``n_rows`` cells, odd ones
    ``n_rows − 1``; the defaults give the authors' 158-cell patch
    (``ajm_honeycomb_14LR.json``), with the same vertex coordinates: the origin is the
    centre of the left end cell of the inclusion, and the central horizontal junction runs
    from (a, 0) to (2a, 0) at the centre of the patch.  Active: the two cells sharing that
    junction and the two at its ends; buffer: the 10 cells around those; passive: the rest.
    Pulled: the outer-side vertices of the leftmost (−1) and rightmost (+1) columns except
    the two corner vertices at the top and bottom of each (21 per side for the defaults).
    Cells are numbered column by column from the left, bottom to top; vertices by x, then y.

    Parameters
    ----------
    n_columns : int
        Number of columns, odd, at least 3.
    n_rows : int
        Cells in the even columns, at least 2.  The central column must hold an even number
        of cells so that a junction lies at its centre: ``n_rows`` odd when
        ``n_columns // 2`` is odd (7, 15, ... columns), even otherwise.
    a : float
        Side length, units of a.
    m_init : float
        Initial myosin on every half-edge of a cell.

    Returns
    -------
    Tissue
        ``l0`` equal to the junction lengths (a).

    Raises
    ------
    ValueError
        For sizes without a central horizontal junction.

    Examples
    --------
    >>> t = hexagonal_patch()
    >>> t.n_cells, [int((t.cell_type == k).sum()) for k in (PASSIVE, BUFFER, ACTIVE)]
    (158, [144, 10, 4])
    >>> [int((t.vertex_pull == s).sum()) for s in (-1, 1)]
    [21, 21]
    """
    nc, nr = int(n_columns), int(n_rows)
    if nc < 3 or nc % 2 == 0:
        raise ValueError(f"n_columns = {n_columns}: expected an odd number >= 3")
    if nr < 2:
        raise ValueError(f"n_rows = {n_rows}: expected at least 2")
    mid = nc // 2
    if (mid % 2 == 1) != (nr % 2 == 1):
        need = "odd" if mid % 2 else "even"
        raise ValueError(f"n_columns = {nc}, n_rows = {nr}: the central column would hold an "
                         f"odd number of cells, so no junction lies at its centre; use an "
                         f"{need} n_rows with {nc} columns")
    if not (math.isfinite(a) and a > 0):
        raise ValueError(f"a = {a}: expected a positive side length")
    # integer lattice: x = X a/2, y = Y √3 a/2 for cell centres and vertices alike
    counts = np.where(np.arange(nc) % 2 == 0, nr, nr - 1)
    col = np.repeat(np.arange(nc), counts)
    row = np.arange(len(col)) - np.repeat(np.cumsum(counts) - counts, counts)
    cx = 3 * (col - (mid - 1))
    cy = 2 * row - (counts[col] - 1)
    vx = cx[:, None] + np.array([2, 1, -1, -2, -1, 1])
    vy = cy[:, None] + np.array([0, 1, 1, 0, -1, -1])
    span = 2 * nr + 3
    key = (vx + 3 * nc) * span + (vy + nr + 1)
    uniq, inv = np.unique(key, return_inverse=True)
    ix, iy = uniq // span - 3 * nc, uniq % span - (nr + 1)
    x = np.stack([0.5 * a * ix, 0.5 * math.sqrt(3.0) * a * iy], axis=1)
    cells = inv.reshape(-1, 6)
    # types: the four cells around the central junction, then their neighbours
    active = ((col == mid) & (np.abs(cy) == 1)) | ((np.abs(col - mid) == 1) & (cy == 0))
    ckey = cx * (4 * span) + cy
    nbr = np.array([(0, 2), (0, -2), (3, 1), (3, -1), (-3, 1), (-3, -1)])
    near = (cx[active][:, None] + nbr[:, 0]) * (4 * span) + cy[active][:, None] + nbr[:, 1]
    ctype = np.full(len(col), PASSIVE, np.int8)
    ctype[np.isin(ckey, near.ravel())] = BUFFER
    ctype[active] = ACTIVE
    # pulled: outer-side vertices of the end columns, not the corners at their top/bottom
    xl, xr = cx[col == 0][0], cx[col == nc - 1][0]
    corner = np.abs(iy) == nr
    pull = np.zeros(len(x), np.int8)
    pull[(ix < xl) & ~(corner & (ix == xl - 1))] = -1
    pull[(ix > xr) & ~(corner & (ix == xr + 1))] = 1
    return Tissue.from_polygons(x, cells, cell_type=ctype, vertex_pull=pull, m_init=m_init)


def central_pair(tissue: Tissue) -> tuple[int, int] | None:
    """The two cells that share the central junction of a hexagonal inclusion.

    Of the inclusion's four active cells, the two sharing the central junction each border
    the three others; the two at its ends border only two.

    Parameters
    ----------
    tissue : Tissue

    Returns
    -------
    (int, int) or None
        The two cells (increasing), or None if the active cells are not such an inclusion.
        Cell indices never change in a run, so this holds for every frame.
    """
    active = np.flatnonzero(tissue.cell_type == ACTIVE)
    if len(active) != 4:
        return None
    ec = tissue.edge_cells()
    inner = ec[np.isin(ec, active).all(axis=1)]
    contacts = np.bincount(inner.ravel(), minlength=tissue.n_cells)[active]
    pair = active[contacts == 3]
    if len(pair) != 2 or len(inner) != 5:
        return None
    return int(pair[0]), int(pair[1])


def hex_special_junctions(tissue: Tissue) -> tuple[int, tuple[int, int, int, int]]:
    """The central and the four shoulder junctions of a hexagonal inclusion.

    The shoulders are the junctions shared by two active cells other than the central one.

    Parameters
    ----------
    tissue : Tissue
        Junction indices change with T1s: pass the tissue of the frame of interest.

    Returns
    -------
    central : int
    shoulders : (int, int, int, int)
        Ordered by the angle of their midpoints about the central junction's midpoint,
        counter-clockwise from the +x axis (upper right, upper left, lower left, lower
        right for the undeformed patch).

    Raises
    ------
    MeshError
        If the active cells are not four cells around one junction.
    """
    pair = central_pair(tissue)
    if pair is None:
        raise MeshError("the tissue has no hexagonal inclusion: expected 4 active cells, two "
                        "sharing a junction and two at its ends")
    active = np.flatnonzero(tissue.cell_type == ACTIVE)
    ec = tissue.edge_cells()
    both = np.flatnonzero(np.isin(ec, active).all(axis=1))
    sides = np.sort(ec[both], axis=1)
    is_central = (sides[:, 0] == pair[0]) & (sides[:, 1] == pair[1])
    central, shoulders = both[is_central], both[~is_central]
    ev = tissue.edge_vertices()
    mid = tissue.x[ev].mean(axis=1)
    d = mid[shoulders] - mid[central[0]]
    shoulders = shoulders[np.argsort(np.arctan2(d[:, 1], d[:, 0]) % (2 * np.pi))]
    return int(central[0]), tuple(int(s) for s in shoulders)


# --- the random CVT patch -------------------------------------------------------------------
def random_patch(n_cells: int = 600, seed: int = 0, a: float = 1.0, box: float | None = None,
                 tol: float = 5e-5, max_iter: int = 20_000, m_init: float = 0.5,
                 progress: bool = False, method: str = "auto", return_info: bool = False):
    """A centroidal Voronoi patch of the paper's Figs. 6-7 (SPEC §4).

    ``n_cells`` points are placed at random in the square [0, L]², no two closer than
    ``a``, with L = sqrt(n_cells A0) and A0 = 3√3/2 a² (L ≈ 39.5 a for 600 cells) unless
    ``box`` gives L.  They are then moved until every point is within ``tol · a`` of the
    centroid of its Voronoi cell clipped to the box (the walls are Voronoi boundaries:
    points near them are mirrored across).  The cells of those points make the tissue:
    cells touching a wall (a one-cell ring) are passive, the others active; vertices on the
    left (x = 0) and right (x = L) walls are pulled (−1, +1), except the four box corners
    (the authors' file types those as top/bottom).

    Parameters
    ----------
    n_cells : int
        Number of cells (at least 4).
    seed : int
        Seed of the random placement; the result is a deterministic function of the
        arguments.
    a : float
        Minimum initial distance between points (the length unit).
    box : float, optional
        Side L of the box, units of a; default sqrt(n_cells · 3√3/2) a.
    tol : float
        Convergence: no centroid further than ``tol · a`` from its point.
    max_iter : int
        Most iterations (Lloyd steps, or trust-region steps of one solve).
    m_init : float
        Initial myosin on every half-edge of a cell.
    progress : bool
        Report the iterations on standard error.
    method : {"auto", "lloyd", "newton"}
        "lloyd": Lloyd's iteration (each point moves to its centroid), as in the paper.
        "newton": trust-region Newton-CG on the CVT energy with its exact sparse Hessian,
        on tiles of about 800 cells with the rest frozen, swept until the whole patch
        meets ``tol`` (Lloyd's iteration count grows with the patch: about 1300 steps for
        600 cells, 7800 for 10⁴).  "auto": Lloyd up to 1000 cells, Newton above.  Both
        stop at the same criterion, a CVT within ``tol``.
    return_info : bool
        Also return a dict: ``seeds`` (N, 2) the generator points, ``iterations``,
        ``max_shift`` (final largest point-centroid distance, a), ``method``, ``box``.

    Returns
    -------
    Tissue or (Tissue, dict)
        Cell i is the cell of point i.  The tissue also carries ``lloyd_iterations``
        (iterations used).

    Raises
    ------
    RuntimeError
        If the tolerance is not met within ``max_iter`` iterations.

    Examples
    --------
    >>> t = random_patch(60, seed=1)
    >>> t.n_cells, round(float(t.cell_areas().mean()), 6)
    (60, 2.598076)
    """
    n = int(n_cells)
    if n < 4:
        raise ValueError(f"n_cells = {n_cells}: expected at least 4")
    if not (math.isfinite(a) and a > 0):
        raise ValueError(f"a = {a}: expected a positive length")
    side = math.sqrt(n * A0_HEX) * a if box is None else float(box)
    if not (math.isfinite(side) and side > 0):
        raise ValueError(f"box = {box}: expected a positive side length")
    if method not in ("auto", "lloyd", "newton"):
        raise ValueError(f"method = {method!r}: expected 'auto', 'lloyd' or 'newton'")
    if method == "auto":
        method = "lloyd" if n <= _LLOYD_MAX_CELLS else "newton"
    rng = np.random.default_rng(seed)
    pts = poisson_points(n, side, a, rng)
    log = _progress_printer(progress)
    if method == "lloyd":
        pts, iters = _lloyd(pts, side, tol * a, max_iter, log)
    else:
        pts, iters = _newton_tiled(pts, side, a, tol * a, max_iter, log)
    cvt = _Voronoi(pts, side)
    shift = float(np.hypot(*(cvt.centroids() - pts).T).max())
    if shift > tol * a:
        raise RuntimeError(f"random_patch: internal error, final shift {shift:.3g} a > tol")
    x, offs, verts = cvt.polygons(merge_tol=1e-9 * side)
    on_wall = (x[:, 0] == 0) | (x[:, 0] == side) | (x[:, 1] == 0) | (x[:, 1] == side)
    face = np.repeat(np.arange(n), np.diff(offs))
    ctype = np.full(n, ACTIVE, np.int8)
    ctype[np.unique(face[on_wall[verts]])] = PASSIVE
    corner = (x[:, 1] == 0) | (x[:, 1] == side)
    pull = np.zeros(len(x), np.int8)
    pull[(x[:, 0] == 0) & ~corner] = -1
    pull[(x[:, 0] == side) & ~corner] = 1
    tissue = Tissue.from_polygons(x, verts, ctype, pull, m_init, offsets=offs)
    tissue.lloyd_iterations = iters
    if return_info:
        return tissue, {"seeds": pts, "iterations": iters, "max_shift": shift,
                        "method": method, "box": side}
    return tissue


def poisson_points(n: int, side: float, min_dist: float, rng) -> np.ndarray:
    """``n`` random points in [0, side]², no two closer than ``min_dist``.

    Vectorised dart throwing: batches of uniform candidates are dropped if they lie within
    ``min_dist`` of an accepted point or of an earlier candidate of the same batch.

    Parameters
    ----------
    n : int
    side : float
    min_dist : float
    rng : numpy.random.Generator

    Returns
    -------
    (n, 2) float64
    """
    pts = np.zeros((0, 2))
    for _ in range(10_000):
        need = n - len(pts)
        if need <= 0:
            break
        cand = rng.random((2 * need + 64, 2)) * side
        if len(pts):
            dist, _ = cKDTree(pts).query(cand, distance_upper_bound=min_dist)
            cand = cand[dist >= min_dist]
        close = cKDTree(cand).query_pairs(min_dist, output_type="ndarray")
        keep = np.ones(len(cand), bool)
        keep[close.max(axis=1)] = False
        pts = np.vstack([pts, cand[keep][:need]])
    if len(pts) < n:
        raise ValueError(f"could not place {n} points at least {min_dist} apart in a "
                         f"{side:.4g} x {side:.4g} box")
    return pts


def _progress_printer(on: bool):
    def log(msg: str) -> None:
        if on:
            print(f"random_patch: {msg}", file=sys.stderr, flush=True)
    return log


def _lloyd(pts, side, tol, max_iter, log):
    """Lloyd's iteration until no point is further than ``tol`` from its centroid."""
    for it in range(max_iter + 1):
        c = _Voronoi(pts, side).centroids()
        shift = float(np.hypot(*(c - pts).T).max())
        if it % 200 == 0:
            log(f"Lloyd step {it}: largest shift {shift:.3g}")
        if shift <= tol:
            log(f"Lloyd converged in {it} steps")
            return pts, it
        pts = c
    raise RuntimeError(f"random_patch: Lloyd's iteration did not reach tol after {max_iter} "
                       f"steps (largest shift {shift:.3g} a); raise max_iter or tol")


def _newton_tiled(pts, side, a, tol, max_iter, log):
    """Trust-region Newton: first tile by tile, then on the whole patch.

    From the random start, one solve over a large patch is slow because its trust region is
    global: wherever the Voronoi topology is about to change, every point takes small
    steps.  A first sweep over tiles of about ``_TILE_CELLS`` points (the others frozen)
    settles those local rearrangements independently; what is left is smooth (mostly
    mismatch along the tile borders), which the global Newton-CG solve then removes in few
    steps.
    """
    n = len(pts)
    band = 4.0 * side / math.sqrt(n)  # mirror points this close to a wall (4 spacings)
    n_tiles = round(math.sqrt(n / _TILE_CELLS))
    total = 0
    for sweep in range(N_SWEEPS if n_tiles > 1 else 0):
        width = side / n_tiles
        cuts = 0.5 * width * (sweep % 2) + width * np.arange(1, n_tiles + sweep % 2)
        edges = np.concatenate([[0.0], cuts[cuts < side - 1e-9 * side], [side]])
        nt = len(edges) - 1
        ti = np.clip(np.searchsorted(edges, pts[:, 0], side="right") - 1, 0, nt - 1)
        tj = np.clip(np.searchsorted(edges, pts[:, 1], side="right") - 1, 0, nt - 1)
        tile = ti * nt + tj
        for k in range(nt * nt):
            i, j = divmod(k, nt)
            rect = (np.array([edges[i], edges[j]]), np.array([edges[i + 1], edges[j + 1]]))
            act = np.flatnonzero(tile == k)
            halo = 4.0 * a
            while True:
                try:
                    pts, it = _newton_block(pts, act, (rect, halo, 4.0 * a), side, band, tol,
                                            max_iter, log)
                    break
                except _HaloTooThin:
                    halo *= 1.5
            total += it
        log(f"tile sweep {sweep} done ({nt} x {nt}), {total} trust-region steps")
    pts, it = _newton_block(pts, np.arange(n), None, side, band, tol, max_iter, log)
    log(f"whole patch: {it} trust-region steps")
    return pts, total + it


def _rect_distance(p, rect):
    lo, hi = rect
    d = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    return np.hypot(d[:, 0], d[:, 1])


class _HaloTooThin(Exception):
    """A block's Voronoi cells depend on points outside its halo."""


def _newton_block(pts, act, tile, side, band, tol, max_iter, log):
    """Minimise the CVT energy over the points ``act`` with all others frozen.

    ``tile`` is None (every point active) or ``(rect, halo, context)``: frozen points
    within ``halo`` of the tile rectangle may have their cells changed (their energy is part
    of the objective), those within ``halo + context`` make those cells exact, the rest are
    left out.  Returns the updated points and the number of trust-region iterations.

    Raises
    ------
    _HaloTooThin
        If a cell of the objective could depend on a left-out point.
    """
    if tile is None:
        sub, n_obj = act, len(act)
    else:
        rect, halo, context = tile
        dist = _rect_distance(pts, rect)
        inside = np.zeros(len(pts), bool)
        inside[act] = True
        obj = np.flatnonzero(~inside & (dist <= halo))
        rest = np.flatnonzero(~inside & (dist > halo) & (dist <= halo + context))
        sub, n_obj = np.concatenate([act, obj, rest]), len(act) + len(obj)
    fixed = pts[sub].copy()
    n_act = len(act)
    cache: dict = {}

    def evaluate(z):
        k = z.tobytes()
        if cache.get("key") != k:
            y = fixed.copy()
            y[:n_act] = z.reshape(-1, 2)
            if np.any((y[:n_act] <= 0) | (y[:n_act] >= side)):
                cache.update(key=k, E=np.inf, g=np.zeros_like(z), H=None, shift=np.inf)
                return cache
            cvt = _Voronoi(y, side, n_eval=n_obj, band=band, strict=tile is None)
            if tile is not None:
                # a left-out point lies further than halo + context from the tile
                room = halo + context - _rect_distance(y[:n_obj], rect)
                if not cvt.exact(n_act, room):
                    raise _HaloTooThin
            E, g, H, shift = cvt.energy_terms(n_act)
            cache.update(key=k, E=E, g=g, H=H, shift=shift, y=y)
        return cache

    state = {"it": 0}

    def stop(intermediate_result):
        state["it"] += 1
        c = evaluate(intermediate_result.x)
        if state["it"] % 20 == 0:
            extra = ""
            if tile is None and os.environ.get("DIAG"):
                y = c["y"]; sh = np.hypot(*(_Voronoi(y, side, band=band).centroids() - y).T)
                from scipy.sparse.csgraph import connected_components as cc_
                bad = np.flatnonzero(sh > 10 * tol)
                pr = cKDTree(y[bad]).query_pairs(3.0, output_type="ndarray")
                ncl = cc_(sp.coo_matrix((np.ones(len(pr)), (pr[:, 0], pr[:, 1])), shape=(len(bad), len(bad))), directed=False)[0] if len(bad) else 0
                extra = f" >tol {int((sh > tol).sum())} >10tol {len(bad)} clusters {ncl} E {c['E']:.6f}"
            log(f"  trust-region step {state['it']}: largest shift {c['shift']:.3g}" + extra)
        if c["shift"] <= tol:
            raise StopIteration

    z0 = pts[act].ravel()
    c0 = evaluate(z0)
    if c0["shift"] <= tol:
        return pts, 0
    n_bad = int(np.count_nonzero(np.abs(c0["g"]) > tol)) // 2 + 1 if os.environ.get("SMALLTR") else n_act
    res = minimize(lambda z: evaluate(z)["E"], z0, jac=lambda z: evaluate(z)["g"],
                   hessp=lambda z, p: evaluate(z)["H"] @ p, method="trust-ncg",
                   callback=stop, options={"maxiter": max_iter, "gtol": 1e-300,
                                           "initial_trust_radius": 0.1 * math.sqrt(n_bad)})
    final = evaluate(res.x)
    if final["shift"] > tol:
        raise RuntimeError(f"random_patch: the trust-region solver stopped ({res.message}) "
                           f"with largest shift {final['shift']:.3g} a > tol after "
                           f"{state['it']} steps; raise max_iter or tol")
    out = pts.copy()
    out[act] = res.x.reshape(-1, 2)
    return out, state["it"]


class _Voronoi:
    """Voronoi cells of the first ``n_eval`` points, clipped to the box [0, side]².

    The points and their mirror images across the walls are triangulated once; each
    Voronoi cell is the fan of triangles (p, c1, c2) over its Delaunay edges, c1 and c2
    being the circumcentres of the two triangles on either side of the edge.
    """

    def __init__(self, pts, side, n_eval=None, band=None, strict=True):
        self.pts, self.side = pts, side
        self.n_eval = len(pts) if n_eval is None else n_eval
        band = 4.0 * side / math.sqrt(len(pts)) if band is None else band
        while True:
            self._build(band)
            if self._inside():
                return
            if band > 2.0 * side:  # every point is mirrored: only a partial set gets here
                if strict:
                    raise MeshError("random_patch: a Voronoi cell is unbounded")
                raise _HaloTooThin
            band *= 2.0

    def _build(self, band):
        p, side = self.pts, self.side
        mirrors = [p]
        for axis, wall in ((0, 0.0), (0, side), (1, 0.0), (1, side)):
            m = p[np.abs(p[:, axis] - wall) < band].copy()
            m[:, axis] = 2.0 * wall - m[:, axis]
            mirrors.append(m)
        self.X = X = np.vstack(mirrors)
        tri = Delaunay(X)
        s, nb = tri.simplices, tri.neighbors
        o = X[s[:, 0]]
        b, c = X[s[:, 1]] - o, X[s[:, 2]] - o
        den = 2.0 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
        b2, c2 = (b * b).sum(axis=1), (c * c).sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            self.cc = o + np.stack([(c[:, 1] * b2 - b[:, 1] * c2) / den,
                                    (b[:, 0] * c2 - c[:, 0] * b2) / den], axis=1)
        self.simplices = s
        t = np.repeat(np.arange(len(s)), 3)
        j = np.tile(np.arange(3), len(s))
        t2 = nb.ravel()
        pa, pb = s[t, (j + 1) % 3], s[t, (j + 2) % 3]
        # each Delaunay edge once (t < t2), plus hull edges (t2 = −1, infinite ridges)
        keep = (t2 > t) | (t2 < 0)
        self.ra, self.rb, self.rt1, self.rt2 = pa[keep], pb[keep], t[keep], t2[keep]
        # fan triangles of the evaluated points: one per (point, Delaunay edge)
        fp = np.concatenate([self.ra, self.rb])
        ft1 = np.concatenate([self.rt1, self.rt1])
        ft2 = np.concatenate([self.rt2, self.rt2])
        nbr = np.concatenate([self.rb, self.ra])
        sel = fp < self.n_eval
        self.fp, self.ft1, self.ft2, self.fnbr = fp[sel], ft1[sel], ft2[sel], nbr[sel]

    def _inside(self) -> bool:
        """True if every evaluated cell is bounded and inside the box (mirrors suffice)."""
        if np.any(self.ft2 < 0):
            return False
        c = np.concatenate([self.cc[self.ft1], self.cc[self.ft2]])
        slack = 1e-9 * self.side
        return bool(np.all((c >= -slack) & (c <= self.side + slack)))

    def _fans(self):
        p = self.X[self.fp]
        u, v = self.cc[self.ft1] - p, self.cc[self.ft2] - p
        area = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
        return p, u, v, area

    def centroids(self) -> np.ndarray:
        """(n_eval, 2) centroids of the clipped Voronoi cells."""
        p, u, v, area = self._fans()
        m = np.bincount(self.fp, area, minlength=self.n_eval)
        w = area / 3.0
        cx = np.bincount(self.fp, w * (u[:, 0] + v[:, 0]), minlength=self.n_eval)
        cy = np.bincount(self.fp, w * (u[:, 1] + v[:, 1]), minlength=self.n_eval)
        return self.pts[: self.n_eval] + np.stack([cx, cy], axis=1) / m[:, None]

    def exact(self, n_act, room) -> bool:
        """Whether the evaluated cells are those of the full point set.

        True if every Delaunay neighbour of the first ``n_act`` points is evaluated, and no
        evaluated cell can see a left-out point: each corner of cell i is the centre of an
        empty circle through p_i of radius r, which stays empty in the full set if no
        left-out point lies within 2r of p_i, i.e. if 2 r <= ``room[i]``.
        """
        n_obj = self.n_eval
        real = self.fnbr < len(self.pts)
        if np.any((self.fp < n_act) & real & (self.fnbr >= n_obj)):
            return False
        p = self.X[self.fp]
        r = np.maximum(np.hypot(*(self.cc[self.ft1] - p).T), np.hypot(*(self.cc[self.ft2] - p).T))
        reach = np.zeros(n_obj)
        np.maximum.at(reach, self.fp, 2.0 * r)
        return bool(np.all(reach <= room))

    def energy_terms(self, n_act):
        """CVT energy of the evaluated cells, gradient and sparse Hessian for the first
        ``n_act`` points, and their largest point-centroid distance."""
        p, u, v, area = self._fans()
        n = self.n_eval
        E = float(np.sum(area / 6.0 * ((u * u).sum(1) + (v * v).sum(1) + (u * v).sum(1))))
        m = np.bincount(self.fp, area, minlength=n)[:n_act]
        w = area / 3.0
        mx = np.bincount(self.fp, w * (u[:, 0] + v[:, 0]), minlength=n)[:n_act]
        my = np.bincount(self.fp, w * (u[:, 1] + v[:, 1]), minlength=n)[:n_act]
        off = np.stack([mx, my], axis=1) / m[:, None]  # centroid − point
        grad = (-2.0 * m[:, None] * off).ravel()
        shift = float(np.hypot(off[:, 0], off[:, 1]).max())
        return E, grad, self._hessian(n_act, m), shift

    def _hessian(self, n_act, mass):
        """d²E/dp_i dp_j for the first n_act points (walls fixed, other points frozen).

        Moving p_i moves each of its Voronoi edges e_ij (length ℓ, distance d_ij between
        the points); with x(s) running along the edge:
        H_ij = (2/d_ij) ∫ (x − p_i)(x − p_j)ᵀ ds and
        H_ii = 2 m_i I − Σ_j (2/d_ij) ∫ (x − p_i)(x − p_i)ᵀ ds.
        """
        X, n_real = self.X, len(self.pts)
        ra, rb, t1, t2 = self.ra, self.rb, self.rt1, self.rt2
        sel = (t2 >= 0) & (ra < n_real) & (rb < n_real) & ((ra < n_act) | (rb < n_act))
        ra, rb, c1, c2 = ra[sel], rb[sel], self.cc[t1[sel]], self.cc[t2[sel]]
        ell = np.hypot(*(c2 - c1).T)
        dij = np.hypot(*(X[rb] - X[ra]).T)
        k = 2.0 * ell / dij

        def seg(pa, pb):
            al, be, ga, et = c1 - pa, c2 - pa, c1 - pb, c2 - pb
            return (k[:, None, None]
                    * ((al[:, :, None] * ga[:, None, :] + be[:, :, None] * et[:, None, :]) / 3.0
                       + (al[:, :, None] * et[:, None, :] + be[:, :, None] * ga[:, None, :])
                       / 6.0))

        pa, pb = X[ra], X[rb]
        hab = seg(pa, pb)
        rows, cols, vals = [], [], []

        def put(i, j, blocks, mask):
            i, j, blocks = i[mask], j[mask], blocks[mask]
            for r in range(2):
                for c in range(2):
                    rows.append(2 * i + r)
                    cols.append(2 * j + c)
                    vals.append(blocks[:, r, c])

        both = (ra < n_act) & (rb < n_act)
        put(ra, rb, hab, both)
        put(rb, ra, np.transpose(hab, (0, 2, 1)), both)
        put(ra, ra, -seg(pa, pa), ra < n_act)
        put(rb, rb, -seg(pb, pb), rb < n_act)
        diag = np.arange(2 * n_act)
        rows.append(diag)
        cols.append(diag)
        vals.append(np.repeat(2.0 * mass, 2))
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                     np.concatenate(cols))),
                             shape=(2 * n_act, 2 * n_act))

    def polygons(self, merge_tol):
        """The clipped cells as polygons: (vertices (V, 2), offsets (N+1,), indices).

        Corners are circumcentres, merged where they coincide within ``merge_tol`` (the
        mirror images make four co-circular points wherever a Voronoi edge meets a wall)
        and snapped onto the walls; repeated corners (zero-length edges) are dropped.
        """
        n, side = self.n_eval, self.side
        s = self.simplices
        tri = np.repeat(np.arange(len(s)), 3)
        pt = s.ravel()
        sel = pt < n
        tri, pt = tri[sel], pt[sel]
        d = self.cc[tri] - self.X[pt]
        order = np.lexsort((np.arctan2(d[:, 1], d[:, 0]), pt))
        tri, pt = tri[order], pt[order]
        used = np.unique(tri)
        cc = self.cc[used]
        # merge coincident corners: connected components of the "closer than tol" graph
        pairs = cKDTree(cc).query_pairs(merge_tol, output_type="ndarray")
        from scipy.sparse.csgraph import connected_components

        g = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                          shape=(len(cc), len(cc)))
        _, comp = connected_components(g, directed=False)
        first = np.full(comp.max() + 1, len(cc))
        np.minimum.at(first, comp, np.arange(len(cc)))
        verts = cc[first]
        for axis in (0, 1):
            col = verts[:, axis]
            col[np.abs(col) <= merge_tol] = 0.0
            col[np.abs(col - side) <= merge_tol] = side
        local = np.searchsorted(used, tri)
        vid = comp[local]
        # drop a corner equal to the previous one of the same cell (cyclically)
        offs = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(pt, minlength=n), out=offs[1:])
        prev = np.arange(len(vid)) - 1
        prev[offs[:-1]] = offs[1:] - 1
        keep = vid != vid[prev]
        vid, pt = vid[keep], pt[keep]
        offs = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(pt, minlength=n), out=offs[1:])
        # renumber the vertices in order of first use
        uniq, first_use, inv = np.unique(vid, return_index=True, return_inverse=True)
        rank = np.empty(len(uniq), np.int64)
        rank[np.argsort(first_use)] = np.arange(len(uniq))
        return verts[uniq[np.argsort(first_use)]], offs, rank[inv]
