"""The random patch of the paper's Figs. 6–7: a centroidal Voronoi tessellation (SPEC §4).

Geometry.  The Voronoi cells of n points clipped to the box [0, L]² come from one Delaunay
triangulation of the points plus their mirror images across the four walls (the walls are
then exact Voronoi boundaries, corners included).  Each cell is the fan of triangles
(p_i, c₁, c₂) over its Delaunay edges, c₁ and c₂ being the circumcentres on either side, so
areas, centroids, the CVT energy

    E(p) = Σ_i ∫_{V_i} |x − p_i|² dx,

its gradient ∂E/∂p_i = 2 m_i (p_i − c_i) (m_i the area, c_i the centroid of cell i) and its
exact sparse Hessian are sums over Delaunay edges, in numpy with no loop over cells.  When
the points move a little, the previous triangulation is repaired by edge flips instead of
calling Qhull again.

Solvers.  A centroidal tessellation is a stationary point of E.  ``method="lloyd"`` is the
paper's Lloyd iteration (each point to its centroid), which converges slowly.
``method="newton"`` minimises E by a trust-region Newton method: a truncated conjugate-
gradient solve of the Newton system (Steihaug), which follows directions of negative
curvature (the energy of a random start is far from convex) and needs only Hessian-vector
products; once a step shows the model is good and the Hessian positive definite, full
Newton steps are taken with a sparse LU factorisation, which converge quadratically.  Large
patches start from tiles made CVTs one by one (:func:`_tiled_start`).  docs/MESH.md says why
and gives the times.
"""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu
from scipy.spatial import Delaunay, QhullError, cKDTree
from tqdm import tqdm

from t1taichi.config import CellType
from t1taichi.mesh.tissue import MeshError, Tissue

__all__ = ["random_patch", "poisson_points"]

A0_HEX = 1.5 * math.sqrt(3.0)  # area of a regular hexagon of side 1: the mean cell area / a²
_METHODS = ("newton", "lloyd")
_DEFAULT_MAX_ITER = {"newton": 5_000, "lloyd": 20_000}
_N_LLOYD_WARMUP = 10  # Lloyd steps before Newton: cheap, and they untangle the random start
_JAMMING = 0.6  # dart throwing stalls beyond about this many points per a² (RSA: 0.69)
_MAX_FLIP_ROUNDS = 30
_TILE_CELLS = 800  # points per tile of the tiled start (method="newton", large patches)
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


# --- clipped Voronoi cells ------------------------------------------------------------------
def _cross(u, v):
    """z-component of u × v for the rows of two (m, 2) arrays."""
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def _locally_delaunay(a, b, c, d):
    """(m,) bool: d is not inside the circumcircle of the CCW triangle (a, b, c), up to
    round-off (mirror images make exactly co-circular quadruples at the walls)."""
    ad, bd, cd = a - d, b - d, c - d
    ta = (ad * ad).sum(1) * _cross(bd, cd)
    tb = (bd * bd).sum(1) * _cross(cd, ad)
    tc = (cd * cd).sum(1) * _cross(ad, bd)
    return ta + tb + tc <= 1e-10 * (np.abs(ta) + np.abs(tb) + np.abs(tc))


def _neighbours(s, n_points):
    """(T, 3) neighbours of CCW triangles ``s``: the triangle across the edge opposite
    vertex k, −1 on the hull (the two sides of an edge are adjacent once sorted by key)."""
    u = s[:, [1, 2, 0]].ravel().astype(np.int64)
    v = s[:, [2, 0, 1]].ravel().astype(np.int64)
    key = np.minimum(u, v) * n_points + np.maximum(u, v)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    pair = np.flatnonzero(sk[1:] == sk[:-1])
    first, second = order[pair], order[pair + 1]
    nb = np.full(len(key), -1, np.int64)
    nb[first] = second // 3
    nb[second] = first // 3
    return nb.reshape(-1, 3)


class _ClippedVoronoi:
    """Voronoi cells of ``pts`` clipped to the box [0, side]², their CVT energy and its
    derivatives.

    Parameters
    ----------
    pts : (n, 2) float64
        Generators, strictly inside the box.
    side : float
        Side L of the box.
    previous : _ClippedVoronoi, optional
        Cells of nearby points.  Their triangulation and mirror set are reused, repaired by
        Lawson edge flips, if the triangles near the box stay positively oriented and the
        real cells stay bounded inside it; otherwise Qhull triangulates anew.

    Attributes
    ----------
    mass : (n,) float64
        Cell areas.
    offset : (n, 2) float64
        Centroid minus generator, c_i − p_i.
    energy : float
        E = Σ_i ∫_{V_i} |x − p_i|² dx.

    Raises
    ------
    MeshError
        If two points coincide (one of them is missing from the triangulation).
    """

    def __init__(self, pts, side, previous=None):
        self.pts, self.side = pts, side
        if previous is None or not self._repair(previous):
            band = 4.0 * side / math.sqrt(len(pts))  # mirror points this close to a wall
            while not self._triangulate(band):
                if band > 2.0 * side:  # every point mirrored: cannot happen for n ≥ 1
                    raise MeshError("random_patch: a clipped Voronoi cell is unbounded")
                band *= 2.0
        self._moments()

    # --- triangulation ------------------------------------------------------------------
    def _points(self, mirrors):
        """The points and their mirror images: mirrors[w] indexes the points reflected
        across wall w (x = 0, x = L, y = 0, y = L)."""
        p, side = self.pts, self.side
        parts = [p]
        walls = ((0, 0.0), (0, side), (1, 0.0), (1, side))
        for (axis, wall), idx in zip(walls, mirrors, strict=True):
            m = p[idx]
            m[:, axis] = 2.0 * wall - m[:, axis]
            parts.append(m)
        return np.vstack(parts)

    def _triangulate(self, band) -> bool:
        """Qhull triangulation of the points and their mirrors within ``band`` of the
        walls; False if these mirrors do not bound every real cell inside the box."""
        p, side, n = self.pts, self.side, len(self.pts)
        self.band = band
        self.mirrors = [np.flatnonzero(np.abs(p[:, axis] - wall) < band)
                        for axis, wall in ((0, 0.0), (0, side), (1, 0.0), (1, side))]
        self.X = X = self._points(self.mirrors)
        try:
            tri = Delaunay(X)
        except QhullError as err:
            raise MeshError(f"random_patch: degenerate points ({err})") from None
        if len(tri.coplanar) and np.any(tri.coplanar[:, 0] < n):
            i = int(tri.coplanar[tri.coplanar[:, 0] < n][0, 0])
            raise MeshError(f"random_patch: point {i} coincides with another point")
        s, nb = tri.simplices.copy(), tri.neighbors.copy()
        # counter-clockwise triangles; neighbour k stays opposite vertex k
        cw = _cross(X[s[:, 1]] - X[s[:, 0]], X[s[:, 2]] - X[s[:, 0]]) < 0
        s[cw, 1], s[cw, 2] = s[cw, 2], s[cw, 1].copy()
        nb[cw, 1], nb[cw, 2] = nb[cw, 2], nb[cw, 1].copy()
        self._set_topology(s, nb)
        return self._geometry()

    def _set_topology(self, s, nb):
        """Edge and fan arrays of the CCW triangles ``s`` with neighbours ``nb``."""
        n = len(self.pts)
        self.simplices, self.neighbours = s, nb
        t = np.repeat(np.arange(len(s)), 3)
        j = np.tile(np.arange(3), len(s))
        t2 = nb.ravel()
        ea, eb = s[t, (j + 1) % 3], s[t, (j + 2) % 3]  # edge opposite vertex j, CCW in t
        inner = t2 > t
        hull = t2 < 0
        # local-Delaunay data: triangles t1, t2 on either side of edge (a, b), c opposite
        # in t1, d opposite in t2
        k = np.argmax(nb[t2[inner]] == t[inner][:, None], axis=1)
        self._quad = np.stack([ea[inner], eb[inner], s[t[inner], j[inner]],
                               s[t2[inner], k], t[inner], t2[inner]], axis=1)
        keep = inner | hull
        ea, eb, et1, et2 = ea[keep], eb[keep], t[keep], t2[keep]
        # fan triangles of the real cells, one per (real point, Delaunay edge)
        fp = np.concatenate([ea, eb])
        sel = fp < n
        self.fp = fp[sel]
        self.ft1 = np.concatenate([et1, et1])[sel]
        self.ft2 = np.concatenate([et2, et2])[sel]
        # Voronoi edges between two real points: those that move when the points do
        real = (ea < n) & (eb < n)
        self.ea, self.eb, self.et1, self.et2 = ea[real], eb[real], et1[real], et2[real]

    def _geometry(self) -> bool:
        """Circumcentres; False if a real cell is unbounded or leaves the box."""
        X, s = self.X, self.simplices
        o = X[s[:, 0]]
        b, c = X[s[:, 1]] - o, X[s[:, 2]] - o
        den = 2.0 * _cross(b, c)
        b2, c2 = (b * b).sum(axis=1), (c * c).sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            self.cc = o + np.stack([(c[:, 1] * b2 - b[:, 1] * c2) / den,
                                    (b[:, 0] * c2 - c[:, 0] * b2) / den], axis=1)
        if np.any(self.ft2 < 0):  # a real point on the hull: its cell is unbounded
            return False
        corners = np.concatenate([self.cc[self.ft1], self.cc[self.ft2]])
        slack = 1e-9 * self.side
        return bool(np.all((corners >= -slack) & (corners <= self.side + slack)))

    def _repair(self, prev) -> bool:
        """Take ``prev``'s triangulation for the moved points, restoring the Delaunay
        property by rounds of independent edge flips; False if that is not possible.

        Only the triangles that can matter to a real cell are checked: those with a vertex
        within half the mirror band of the box (real cells' circumcircles reach about one
        spacing past the walls; the band is four), and their neighbours for orientation.
        """
        X = self._points(prev.mirrors)
        self.X, self.mirrors, self.band = X, prev.mirrors, prev.band
        lo = np.maximum(-X, X - self.side).clip(min=0.0)
        near = np.hypot(lo[:, 0], lo[:, 1]) < 0.5 * self.band
        s, quad, topo = prev.simplices, prev._quad, prev
        tri = near[s].any(axis=1)
        nb = prev.neighbours[tri]
        checked = tri.copy()
        checked[nb[nb >= 0]] = True
        sc = s[checked]
        if np.any(_cross(X[sc[:, 1]] - X[sc[:, 0]], X[sc[:, 2]] - X[sc[:, 0]]) <= 0.0):
            return False
        for _ in range(_MAX_FLIP_ROUNDS):  # flips of convex quadrilaterals keep orientation
            tri = near[s].any(axis=1)
            edges = quad[tri[quad[:, 4]] | tri[quad[:, 5]]]
            bad = ~_locally_delaunay(*(X[edges[:, q]] for q in range(4)))
            if not bad.any():
                break
            s = _flip(s, edges[bad])
            self._set_topology(s, _neighbours(s, len(X)))
            quad, topo = self._quad, self
        else:
            return False
        if topo is prev:  # no flip: share the topology arrays
            for name in ("simplices", "neighbours", "_quad", "fp", "ft1", "ft2", "ea", "eb",
                         "et1", "et2"):
                setattr(self, name, getattr(prev, name))
        return self._geometry()

    # --- moments, energy and derivatives -------------------------------------------------
    def _moments(self):
        n = len(self.pts)
        p = self.X[self.fp]
        u, v = self.cc[self.ft1] - p, self.cc[self.ft2] - p
        area = 0.5 * np.abs(_cross(u, v))
        self.mass = np.bincount(self.fp, area, minlength=n)
        w = area / 3.0
        first = np.stack([np.bincount(self.fp, w * (u[:, 0] + v[:, 0]), minlength=n),
                          np.bincount(self.fp, w * (u[:, 1] + v[:, 1]), minlength=n)], axis=1)
        self.offset = first / self.mass[:, None]
        self.energy = float(np.sum(area / 6.0 * ((u * u).sum(1) + (v * v).sum(1)
                                                 + (u * v).sum(1))))

    @property
    def centroids(self) -> np.ndarray:
        """(n, 2) centroids of the clipped cells."""
        return self.pts + self.offset

    @property
    def shift(self) -> float:
        """Largest generator–centroid distance."""
        return float(np.sqrt((self.offset ** 2).sum(axis=1).max()))

    def gradient(self) -> np.ndarray:
        """(2n,) ∂E/∂p, interleaved (x₀, y₀, x₁, ...): 2 m_i (p_i − c_i)."""
        return (-2.0 * self.mass[:, None] * self.offset).ravel()

    def hessian(self) -> sp.csr_matrix:
        """(2n, 2n) exact Hessian of E (the walls fixed), interleaved like ``gradient``.

        Moving p_j moves the Voronoi edge e_ij (d_ij the distance between the generators);
        with x running along the edge,
        H_ij = (2/d_ij) ∫_{e_ij} (x − p_i)(x − p_j)ᵀ ds and
        H_ii = 2 m_i I − Σ_j (2/d_ij) ∫_{e_ij} (x − p_i)(x − p_i)ᵀ ds.
        Wall edges (bisectors of a point and its own mirror) do not move.
        """
        n = len(self.pts)
        ia, ib = self.ea, self.eb
        c1, c2 = self.cc[self.et1], self.cc[self.et2]
        pa, pb = self.pts[ia], self.pts[ib]
        k = 2.0 * np.hypot(*(c2 - c1).T) / np.hypot(*(pb - pa).T)

        def seg(qa, qb):
            # k ∫₀¹ (x(t) − qa)(x(t) − qb)ᵀ dt with x(t) = c1 + t (c2 − c1), as (m, 4)
            al, be, ga, et = c1 - qa, c2 - qa, c1 - qb, c2 - qb
            out = np.empty((len(k), 4))
            for r in range(2):
                for c in range(2):
                    out[:, 2 * r + c] = k * ((al[:, r] * ga[:, c] + be[:, r] * et[:, c]) / 3.0
                                             + (al[:, r] * et[:, c] + be[:, r] * ga[:, c])
                                             / 6.0)
            return out

        hab = seg(pa, pb)
        saa, sbb = seg(pa, pa), seg(pb, pb)
        diag = np.stack([np.bincount(ia, -saa[:, q], minlength=n)
                         + np.bincount(ib, -sbb[:, q], minlength=n) for q in range(4)], axis=1)
        diag[:, 0] += 2.0 * self.mass
        diag[:, 3] += 2.0 * self.mass
        # 2 × 2 blocks: (i, i) for every point, (a, b) and (b, a) for every real edge
        bi = np.concatenate([np.arange(n), ia, ib])
        bj = np.concatenate([np.arange(n), ib, ia])
        blocks = np.concatenate([diag, hab, hab[:, [0, 2, 1, 3]]])
        r, c = np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1])
        rows = (2 * bi[:, None] + r).ravel()
        cols = (2 * bj[:, None] + c).ravel()
        return sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(2 * n, 2 * n))

    # --- the tessellation as polygons -----------------------------------------------------
    def polygons(self, merge_tol):
        """The clipped cells as CCW polygons sharing vertices.

        Corners are circumcentres, merged where they coincide within ``merge_tol`` (four
        co-circular points wherever a Voronoi edge meets a wall: a point, a neighbour and
        their mirrors) and snapped onto the walls; repeated corners of a cell are dropped.

        Returns
        -------
        x : (V, 2) float64
            Vertices, numbered in order of first use.
        offsets : (n + 1,) int64
        verts : (offsets[-1],) int64
            CSR of each cell's vertices, counter-clockwise.
        """
        n, side = len(self.pts), self.side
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
        pairs = cKDTree(cc).query_pairs(merge_tol, output_type="ndarray")
        graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                              shape=(len(cc), len(cc)))
        _, comp = connected_components(graph, directed=False)
        first = np.full(comp.max() + 1, len(cc))
        np.minimum.at(first, comp, np.arange(len(cc)))
        x = cc[first]
        for axis in (0, 1):
            col = x[:, axis]
            col[np.abs(col) <= merge_tol] = 0.0
            col[np.abs(col - side) <= merge_tol] = side
        vid = comp[np.searchsorted(used, tri)]
        offsets = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(pt, minlength=n), out=offsets[1:])
        prev = np.arange(len(vid)) - 1
        prev[offsets[:-1]] = offsets[1:] - 1
        keep = vid != vid[prev]
        vid, pt = vid[keep], pt[keep]
        np.cumsum(np.bincount(pt, minlength=n), out=offsets[1:])
        uniq, first_use, inv = np.unique(vid, return_index=True, return_inverse=True)
        rank = np.empty(len(uniq), np.int64)
        rank[np.argsort(first_use)] = np.arange(len(uniq))
        return x[uniq[np.argsort(first_use)]], offsets, rank[inv.ravel()]


def _flip(s, quad):
    """Flip the non-Delaunay edges ``quad`` rows (a, b, c, d, t1, t2) of triangulation
    ``s``, as many as touch distinct triangles; returns the new (T, 3) triangles."""
    e = np.arange(len(quad))
    owner = np.full(len(s), len(quad))
    np.minimum.at(owner, quad[:, 4], e)
    np.minimum.at(owner, quad[:, 5], e)
    q = quad[(owner[quad[:, 4]] == e) & (owner[quad[:, 5]] == e)]
    a, b, c, d, t1, t2 = q.T
    s = s.copy()
    # the quadrilateral is a, d, b, c counter-clockwise; the new diagonal is c-d
    s[t1] = np.stack([a, d, c], axis=1)
    s[t2] = np.stack([d, b, c], axis=1)
    return s


# --- solvers --------------------------------------------------------------------------------
def _trial(cells, step, margin):
    """The cells of the moved points, or None if a point would leave the box (or come
    within ``margin`` of a wall) or two points would merge."""
    q = cells.pts + step.reshape(-1, 2)
    if not np.all((q > margin) & (q < cells.side - margin)):
        return None
    try:
        return _ClippedVoronoi(q, cells.side, previous=cells)
    except MeshError:
        return None


def _lloyd(pts, side, tol, max_iter, bar):
    """Lloyd's iteration (each point to its centroid) until the largest move is ≤ ``tol``.

    Returns the cells of the last points, the number of steps taken and whether it
    converged.
    """
    cells = _ClippedVoronoi(pts, side)
    it = 0
    while cells.shift > tol and it < max_iter:
        it += 1
        cells = _ClippedVoronoi(cells.centroids, side, previous=cells)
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


def _tiled_start(pts, side, tol, bar):
    """Points of a large patch relaxed tile by tile: the box is cut into k × k square tiles
    of about ``_TILE_CELLS`` points, and each tile's points are made a CVT of their tile
    (its sides as walls) to ``tol``.  Solving many small problems is much cheaper than the
    cascade of rearrangements a random start goes through in one large one; what is left
    for the whole box is mostly the seams.  Returns the points, or ``pts`` when k < 2.
    """
    k = math.isqrt(len(pts) // _TILE_CELLS)
    if k < 2:
        return pts
    w = side / k
    ij = np.minimum((pts // w).astype(np.int64), k - 1)
    tile = ij[:, 0] * k + ij[:, 1]
    out = pts.copy()
    for t in range(k * k):
        bar.set_postfix(tile=f"{t + 1}/{k * k}")
        sel = np.flatnonzero(tile == t)
        origin = w * np.array([t // k, t % k], np.float64)
        local = np.clip(pts[sel] - origin, 1e-6 * w, (1.0 - 1e-6) * w)
        cells, _, _ = _newton(local, w, tol, _DEFAULT_MAX_ITER["newton"], _NO_BAR)
        out[sel] = cells.pts + origin
    return out


class _NoBar:
    """Stands in for a tqdm bar where no progress is shown."""

    def update(self, n):
        pass

    def set_postfix(self, **kwargs):
        pass


_NO_BAR = _NoBar()


def _newton(pts, side, tol, max_iter, bar):
    """Lloyd warm-up, then trust-region Newton steps, then full Newton steps.

    Trust region (Nocedal & Wright, Alg. 4.1 with Steihaug's CG, Alg. 7.2): the radius
    (Euclidean norm of the whole step, units of a) is set to half the step when the energy
    falls by less than a quarter of the model's prediction and doubled when the step reached the
    boundary and the model was good (ratio > ¾).  After a good interior step, a full
    Newton step by sparse LU is tried (kept only if H is positive definite and E falls as
    predicted); a failed try doubles the number of trust-region steps before the next.
    Returns like :func:`_lloyd`.
    """
    n = len(pts)
    cells, it, done = _lloyd(pts, side, tol, min(_N_LLOYD_WARMUP, max_iter), bar)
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
                 progress: bool = False, method: str = "newton") -> Tissue:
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
        of a large patch come on top).  Default 5 000 for Newton, 20 000 for Lloyd.
    m_init : float
        Initial myosin on every half-edge of a cell.
    progress : bool
        Show a progress bar (iterations, largest shift) on standard error.
    method : {"newton", "lloyd"}
        "newton" (default): for 3200 cells or more, tiles of about 800 cells made CVTs one
        by one first; then 10 Lloyd steps, trust-region Newton steps on the CVT energy and
        full Newton steps with a sparse direct solve near the end (module docstring;
        docs/MESH.md gives times: under a second for 600 cells, about 20 minutes for 10⁵).
        "lloyd": plain Lloyd iterations, as in the paper (about 2500 steps for 600 cells).
        Both stop at the same criterion; from the same start they generally end in different
        tessellations (the energy has many local minima).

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
    n = int(n_cells)
    side = float(box) if box is not None else math.sqrt(n * A0_HEX) * a
    if n / side ** 2 > _JAMMING / a ** 2:
        raise ValueError(f"box = {side:.4g}: too small for {n} points at least a = {a:g} "
                         f"apart (need a side of at least {math.sqrt(n / _JAMMING) * a:.4g})")
    limit = _DEFAULT_MAX_ITER[method] if max_iter is None else int(max_iter)
    pts = poisson_points(n, side, a, np.random.default_rng(seed))
    with tqdm(desc=f"random_patch ({method})", unit="step", file=sys.stderr,
              disable=not progress) as bar:
        if method == "newton":
            start = _tiled_start(pts, side, max(tol, _TILE_TOL) * a, bar)
            cells, iterations, _ = _newton(start, side, tol * a, limit, bar)
        else:
            cells, iterations, _ = _lloyd(pts, side, tol * a, limit, bar)
    cells = _ClippedVoronoi(cells.pts, side)  # the final cells from a fresh triangulation
    shift = cells.shift
    converged = shift <= tol * a
    if not converged:
        warnings.warn(f"random_patch: {method} stopped after {iterations} iterations with a "
                      f"largest point-centroid distance of {shift / a:.2g} a > tol = {tol:g} a "
                      "(raise max_iter or tol)", RuntimeWarning, stacklevel=2)
    tissue = _tissue(cells, side, m_init)
    tissue.lloyd_iterations = iterations
    tissue.lloyd_shift = shift
    tissue.cvt_points = cells.pts.copy()
    return tissue
