"""Voronoi cells of points clipped to a square box: geometry, CVT energy and derivatives.

The Voronoi cells of n points clipped to the box [0, L]² come from one Delaunay
triangulation of the points plus their mirror images across the four walls (the walls are
then exact Voronoi boundaries, corners included).  Each cell is the fan of triangles
(p_i, c₁, c₂) over its Delaunay edges, c₁ and c₂ being the circumcentres on either side, so
areas, centroids, the CVT energy

    E(p) = Σ_i ∫_{V_i} |x − p_i|² dx,

its gradient ∂E/∂p_i = 2 m_i (p_i − c_i) (m_i the area, c_i the centroid of cell i) and its
exact sparse Hessian are sums over Delaunay edges, in numpy with no loop over cells.  When
the points move a little, the previous triangulation is repaired by edge flips instead of
calling Qhull again.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import Delaunay, QhullError, cKDTree

from t1taichi.mesh.tissue import MeshError

__all__ = ["ClippedVoronoi"]

_MAX_FLIP_ROUNDS = 30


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


class ClippedVoronoi:
    """Voronoi cells of ``pts`` clipped to the box [0, side]², their CVT energy and its
    derivatives.

    Parameters
    ----------
    pts : (n, 2) float64
        Generators, strictly inside the box.
    side : float
        Side L of the box.
    previous : ClippedVoronoi, optional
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

