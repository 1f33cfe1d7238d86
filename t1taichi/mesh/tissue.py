"""The host-side half-edge mesh of a finite open patch (docs/MESH.md).

Junction ``e`` owns half-edges ``2e`` and ``2e+1`` (``twin(h) = h ^ 1``); every half-edge has
the cell on its left in ``he_face`` (−1 for the outside pseudo-cell), cells run
counter-clockwise through ``he_next``, and the outside loop is linked too (clockwise around
the patch, the outside on its left).  Element counts stay compact: the topology primitives
(:mod:`t1taichi.mesh.topology`) remove by swapping with the last element, so arrays never hold
dead slots.
"""

from __future__ import annotations

import numpy as np

from t1taichi.config import CELL_TYPES, CellType
from t1taichi.frame import side_moments

__all__ = ["Tissue", "MeshError", "PASSIVE", "BUFFER", "ACTIVE", "CELL_TYPE_NAMES"]

#: :class:`t1taichi.config.CellType` members and names under the mesh package's names.
PASSIVE, BUFFER, ACTIVE = CellType.PASSIVE, CellType.BUFFER, CellType.ACTIVE
CELL_TYPE_NAMES = CELL_TYPES


class MeshError(ValueError):
    """The mesh is invalid or a topology change is not allowed; the message names where."""


def _csr(cells):
    """(offsets (C+1,) int64, vertices (n,) int64) from a list of sequences or a CSR pair."""
    if (isinstance(cells, tuple) and len(cells) == 2
            and all(isinstance(c, np.ndarray) and c.ndim == 1 for c in cells)):
        offsets, verts = np.asarray(cells[0], np.int64), np.asarray(cells[1], np.int64)
        if len(offsets) and offsets[0] == 0 and offsets[-1] == len(verts):
            return offsets, verts
        raise MeshError("a CSR cell list needs offsets starting at 0 and ending at the number "
                        "of indices")
    lens = np.array([len(c) for c in cells], np.int64)
    offsets = np.concatenate([[0], np.cumsum(lens)])
    verts = (np.concatenate([np.asarray(c, np.int64) for c in cells]) if len(cells)
             else np.zeros(0, np.int64))
    return offsets, verts


class Tissue:
    """A patch of polygonal cells as half-edge arrays (see the module docstring).

    Attributes
    ----------
    x : (V, 2) float64
        Vertex positions (a).
    he_origin, he_face, he_next : (2E,) int32
        Origin vertex, left cell (−1 outside) and next half-edge of each half-edge.
    cell_he : (C,) int32
        First half-edge of each cell (its CCW cycle starts there).
    cell_type : (C,) int8
        :class:`~t1taichi.config.CellType` codes.
    vertex_pull : (V,) int8
        −1 pulled left, +1 pulled right, 0 not pulled.
    l0 : (E,) float64
        Rest length per junction (a).
    myosin : (2E,) float64
        Myosin per half-edge, on the side of its cell (0 on outside half-edges).
    dirty_vertices, dirty_edges, dirty_cells : set of int
        Elements touched by topology primitives since ``clear_dirty()``.
    vertex_index_builds : int
        How often the vertex -> half-edge index was built (:meth:`vertex_half_edges`).
    """

    def __init__(self, x, he_origin, he_face, he_next, cell_he, cell_type, vertex_pull, l0,
                 myosin):
        self.x = np.ascontiguousarray(x, np.float64)
        self.he_origin = np.ascontiguousarray(he_origin, np.int32)
        self.he_face = np.ascontiguousarray(he_face, np.int32)
        self.he_next = np.ascontiguousarray(he_next, np.int32)
        self.cell_he = np.ascontiguousarray(cell_he, np.int32)
        self.cell_type = np.ascontiguousarray(cell_type, np.int8)
        self.vertex_pull = np.ascontiguousarray(vertex_pull, np.int8)
        self.l0 = np.ascontiguousarray(l0, np.float64)
        self.myosin = np.ascontiguousarray(myosin, np.float64)
        self._vertex_he = None  # vertex -> one outgoing half-edge (vertex_half_edges)
        self.vertex_index_builds = 0
        self.clear_dirty()

    # --- construction ---------------------------------------------------------------------
    @classmethod
    def from_polygons(cls, x, cells, cell_type=None, vertex_pull=None, m_init=0.5):
        """Build a tissue from vertex positions and CCW cell polygons.

        Parameters
        ----------
        x : (V, 2) array_like
            Vertex positions (a).
        cells : list of sequences of int, or (offsets, indices) CSR pair
            Each cell's vertices, counter-clockwise.
        cell_type : (C,) array_like of int, optional
            Default: all passive.
        vertex_pull : (V,) array_like of int, optional
            Default: none pulled.
        m_init : float
            Initial myosin on every half-edge of a real cell.

        Raises
        ------
        MeshError
            Naming the cell or vertex that is wrong.

        Examples
        --------
        >>> t = Tissue.from_polygons([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1, 2, 3]])
        >>> t.n_cells, t.n_edges, t.n_vertices
        (1, 4, 4)
        """
        x = np.asarray(x, np.float64)
        if x.ndim != 2 or x.shape[1] != 2 or not np.all(np.isfinite(x)):
            raise MeshError(f"vertex positions must be a finite (V, 2) array, got shape "
                            f"{x.shape}")
        offsets, verts = _csr(cells)
        nv, nc = len(x), len(offsets) - 1
        ns = np.diff(offsets)
        if nc == 0:
            raise MeshError("a tissue needs at least one cell")
        if np.any(ns < 3):
            c = int(np.flatnonzero(ns < 3)[0])
            raise MeshError(f"cell {c} has {ns[c]} vertices: a cell needs at least 3")
        if verts.min() < 0 or verts.max() >= nv:
            bad = int(np.flatnonzero((verts < 0) | (verts >= nv))[0])
            c = int(np.searchsorted(offsets, bad, side="right") - 1)
            raise MeshError(f"cell {c} refers to vertex {verts[bad]}, but there are {nv} "
                            "vertices")
        face = np.repeat(np.arange(nc), ns)
        # duplicate vertices inside a cell
        pair = face * nv + verts
        srt = np.sort(pair)
        dup = np.flatnonzero(srt[1:] == srt[:-1])
        if len(dup):
            c, v = divmod(int(srt[dup[0]]), nv)
            raise MeshError(f"cell {c} lists vertex {v} twice")
        nxt = np.arange(len(verts)) + 1
        last = offsets[1:] - 1
        nxt[last] = offsets[:-1]
        a, b = verts, verts[nxt]
        key = np.minimum(a, b) * nv + np.maximum(a, b)
        order = np.argsort(key, kind="stable")
        ks = key[order]
        starts = np.flatnonzero(np.concatenate([[True], ks[1:] != ks[:-1]]))
        counts = np.diff(np.concatenate([starts, [len(ks)]]))
        if np.any(counts > 2):
            g = int(np.flatnonzero(counts > 2)[0])
            idx = order[starts[g]: starts[g] + counts[g]]
            u, w = divmod(int(ks[starts[g]]), nv)
            raise MeshError(f"the edge between vertices {u} and {w} is shared by "
                            f"{counts[g]} cells ({', '.join(str(int(face[i])) for i in idx)})")
        ne = len(starts)
        first = order[starts]
        second = np.full(ne, -1, np.int64)
        two = counts == 2
        second[two] = order[starts[two] + 1]
        same = two & (a[first] == a[np.where(two, second, first)])
        if np.any(same):
            g = int(np.flatnonzero(same)[0])
            raise MeshError(f"cells {face[first[g]]} and {face[second[g]]} run through the edge "
                            f"{a[first[g]]}-{b[first[g]]} in the same direction: one of them "
                            "is not counter-clockwise")
        he_origin = np.empty(2 * ne, np.int64)
        he_face = np.full(2 * ne, -1, np.int64)
        he_origin[0::2] = a[first]
        he_origin[1::2] = b[first]
        he_face[0::2] = face[first]
        he_face[1::2][two] = face[second[two]]
        t = cls._link(x, he_origin, he_face, offsets, verts, cell_type, vertex_pull, m_init)
        t.validate()
        return t

    @classmethod
    def from_arrays(cls, x, edge_vertices, edge_cells, cell_offsets, cell_vertices, cell_type,
                    vertex_pull, l0, myosin_per_edge):
        """Rebuild exactly the tissue these arrays were taken from (same numbering, same cycle
        starts, same next pointers): the inverse of ``edge_vertices()``, ``edge_cells()``,
        ``cell_csr()`` (used to resume a run bit for bit)."""
        ev = np.asarray(edge_vertices, np.int64)
        ec = np.asarray(edge_cells, np.int64)
        t = cls._link(np.asarray(x, np.float64), ev.ravel(), ec.ravel(),
                      np.asarray(cell_offsets, np.int64), np.asarray(cell_vertices, np.int64),
                      cell_type, vertex_pull, 0.0)
        t.l0 = np.array(l0, np.float64)
        t.myosin = np.array(myosin_per_edge, np.float64).reshape(-1)
        t.validate()
        return t

    @classmethod
    def _link(cls, x, he_origin, he_face, offsets, verts, cell_type, vertex_pull, m_init):
        """Next pointers (cells from the CSR cycles, the outside loop from the topology)."""
        nv, nc, nh = len(x), len(offsets) - 1, len(he_origin)
        dest = he_origin[np.arange(nh) ^ 1]
        key = he_origin * nv + dest
        korder = np.argsort(key)
        ksorted = key[korder]
        ns = np.diff(offsets)
        nxt_i = np.arange(len(verts)) + 1
        nxt_i[offsets[1:] - 1] = offsets[:-1]
        ckey = verts * nv + verts[nxt_i]
        pos = np.searchsorted(ksorted, ckey)
        pos = np.minimum(pos, nh - 1)
        hid = korder[pos]
        face = np.repeat(np.arange(nc), ns)
        bad = (ksorted[pos] != ckey) | (he_face[hid] != face)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise MeshError(f"cell {face[i]}: no half-edge {verts[i]}->{verts[nxt_i[i]]} with "
                            "that cell on its left")
        he_next = np.full(nh, -1, np.int64)
        he_next[hid] = hid[nxt_i]
        outside = np.flatnonzero(he_face < 0)
        if len(outside):
            starts_at = np.full(nv, -1, np.int64)
            o = he_origin[outside]
            cnt = np.bincount(o, minlength=nv)
            if np.any(cnt > 1):
                v = int(np.flatnonzero(cnt > 1)[0])
                raise MeshError(f"vertex {v}: the boundary passes through it {cnt[v]} times "
                                "(non-manifold patch)")
            starts_at[o] = outside
            he_next[outside] = starts_at[dest[outside]]
        cell_he = hid[offsets[:-1]]
        ctype = (np.full(nc, CellType.PASSIVE, np.int8) if cell_type is None
                 else np.asarray(cell_type, np.int8))
        if ctype.shape != (nc,):
            raise MeshError(f"cell_type has shape {ctype.shape}, expected ({nc},)")
        pull = np.zeros(nv, np.int8) if vertex_pull is None else np.asarray(vertex_pull,
                                                                             np.int8)
        if pull.shape != (nv,):
            raise MeshError(f"vertex_pull has shape {pull.shape}, expected ({nv},)")
        lv = x[dest[0::2]] - x[he_origin[0::2]]
        l0 = np.hypot(lv[:, 0], lv[:, 1])
        myosin = np.where(he_face >= 0, float(m_init), 0.0)
        return cls(x, he_origin, he_face, he_next, cell_he, ctype, pull, l0, myosin)

    def copy(self) -> Tissue:
        """A deep copy."""
        return Tissue(self.x.copy(), self.he_origin.copy(), self.he_face.copy(),
                      self.he_next.copy(), self.cell_he.copy(), self.cell_type.copy(),
                      self.vertex_pull.copy(), self.l0.copy(), self.myosin.copy())

    def clear_dirty(self) -> None:
        """Forget which elements topology primitives touched."""
        self.dirty_vertices: set[int] = set()
        self.dirty_edges: set[int] = set()
        self.dirty_cells: set[int] = set()

    # --- sizes and derived arrays ---------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return len(self.x)

    @property
    def n_edges(self) -> int:
        return len(self.he_origin) // 2

    @property
    def n_cells(self) -> int:
        return len(self.cell_he)

    def he_dest(self) -> np.ndarray:
        """Destination vertex of each half-edge, (2E,)."""
        return self.he_origin[np.arange(len(self.he_origin)) ^ 1]

    def he_prev(self) -> np.ndarray:
        """Previous half-edge in each face cycle, (2E,)."""
        prev = np.empty_like(self.he_next)
        prev[self.he_next] = np.arange(len(self.he_next), dtype=prev.dtype)
        return prev

    def edge_vertices(self) -> np.ndarray:
        """(E, 2) int32: origins of half-edges 2e and 2e+1."""
        return self.he_origin.reshape(-1, 2).copy()

    def edge_cells(self) -> np.ndarray:
        """(E, 2) int32: left cells of half-edges 2e and 2e+1 (−1 outside)."""
        return self.he_face.reshape(-1, 2).copy()

    def cell_nsides(self) -> np.ndarray:
        """(C,) number of junctions of each cell."""
        f = self.he_face
        return np.bincount(f[f >= 0], minlength=self.n_cells)

    def vertex_degree(self) -> np.ndarray:
        """(V,) number of junctions at each vertex."""
        return np.bincount(self.he_origin, minlength=self.n_vertices)

    def vertex_boundary(self) -> np.ndarray:
        """(V,) bool: the vertex touches the outside."""
        b = np.zeros(self.n_vertices, bool)
        b[self.he_origin[self.he_face < 0]] = True
        return b

    def edge_boundary(self) -> np.ndarray:
        """(E,) bool: the junction separates a cell from the outside."""
        return (self.he_face.reshape(-1, 2) < 0).any(axis=1)

    def edge_lengths(self) -> np.ndarray:
        """(E,) junction lengths (a)."""
        d = self.x[self.he_origin[1::2]] - self.x[self.he_origin[0::2]]
        return np.hypot(d[:, 0], d[:, 1])

    def cell_hedges(self, max_sides: int | None = None) -> np.ndarray:
        """(C, max_sides) int32 half-edges of each cell, CCW from ``cell_he``, −1 padded."""
        ns = self.cell_nsides()
        width = int(ns.max()) if max_sides is None else int(max_sides)
        if ns.max() > width:
            raise MeshError(f"cell {int(np.argmax(ns))} has {ns.max()} sides, more than "
                            f"max_sides = {width}")
        out = np.full((self.n_cells, width), -1, np.int32)
        cur = self.cell_he.astype(np.int64)
        for j in range(int(ns.max())):
            live = j < ns
            out[live, j] = cur[live]
            cur = self.he_next[cur]
        return out

    def face_cycle(self, h: int) -> list[int]:
        """The half-edges of the face cycle through half-edge h, from h (a walk along
        ``he_next``: cheap for one cell, unlike the whole-mesh arrays)."""
        hs = [int(h)]
        g = int(self.he_next[h])
        while g != hs[0]:
            hs.append(g)
            g = int(self.he_next[g])
        return hs

    def cell_hedges_rows(self, cells, max_sides: int) -> np.ndarray:
        """Rows of :meth:`cell_hedges` for some cells, (n, max_sides) int32."""
        cells = np.asarray(cells, np.int64)
        out = np.full((len(cells), int(max_sides)), -1, np.int32)
        for i, c in enumerate(cells):
            h0 = h = int(self.cell_he[c])
            j = 0
            while True:
                if j >= max_sides:
                    raise MeshError(f"cell {c} has more than max_sides = {max_sides} sides")
                out[i, j] = h
                j += 1
                h = int(self.he_next[h])
                if h == h0:
                    break
        return out

    def cell_csr(self):
        """(offsets (C+1,) int64, vertices int32): each cell's vertices CCW from ``cell_he``."""
        ns = self.cell_nsides()
        hes = self.cell_hedges()
        mask = np.arange(hes.shape[1])[None, :] < ns[:, None]
        offsets = np.concatenate([[0], np.cumsum(ns)]).astype(np.int64)
        return offsets, self.he_origin[hes[mask]].astype(np.int32)

    def _cell_moments(self, order):
        """:func:`~t1taichi.frame.side_moments` of the cells over their half-edges."""
        inner = self.he_face >= 0
        return side_moments(self.x, self.he_face[inner], self.he_origin[inner],
                            self.he_dest()[inner], self.n_cells, order=order)

    def cell_areas(self) -> np.ndarray:
        """(C,) signed areas (a²), positive for CCW cells."""
        return self._cell_moments(0)[0]

    def cell_perimeters(self) -> np.ndarray:
        """(C,) perimeters (a)."""
        inner = self.he_face >= 0
        return np.bincount(self.he_face[inner], np.repeat(self.edge_lengths(), 2)[inner],
                           minlength=self.n_cells)

    def cell_centroids(self) -> np.ndarray:
        """(C, 2) polygon centroids (a)."""
        return self._cell_moments(1)[1]

    def euler_characteristic(self) -> int:
        """V − E + C (1 for a disc-shaped patch)."""
        return self.n_vertices - self.n_edges + self.n_cells

    def vertex_outgoing(self) -> np.ndarray:
        """(V, 4) int32 outgoing half-edges of each vertex in CCW order, starting from the one
        whose left cell has the smallest id (the outside first), −1 padded."""
        return self._outgoing_all()

    def vertex_outgoing_rows(self, vertices) -> np.ndarray:
        """Rows of :meth:`vertex_outgoing` for some vertices, (n, 4) int32, walked around
        each from :meth:`vertex_half_edges` (cost ∝ the number of rows, not of half-edges)."""
        return self._outgoing_local(vertices)

    def vertex_half_edges(self, vertices) -> np.ndarray:
        """One outgoing half-edge of each of some vertices, (n,) int64 (−1: none).

        Read from an index that the topology primitives (:mod:`t1taichi.mesh.topology`) keep
        up to date, so the few vertices of a T1 cost no pass over the mesh.  Any other change
        of the arrays may leave entries stale: an entry must name a half-edge leaving its
        vertex, and where one does not, the index is rebuilt in one pass (counted in
        ``vertex_index_builds``).
        """
        v = np.asarray(vertices, np.int64).reshape(-1)
        idx = self._vertex_he
        if idx is not None and len(idx) >= self.n_vertices:
            h = idx[v]
            ok = (h >= 0) & (h < len(self.he_origin))
            ok[ok] = self.he_origin[h[ok]] == v[ok]
            if ok.all():
                return h
        idx = np.full(self.n_vertices, -1, np.int64)
        idx[self.he_origin] = np.arange(len(self.he_origin))
        self._vertex_he = idx
        self.vertex_index_builds += 1
        return idx[v]

    def vertex_half_edge(self, v: int) -> int:
        """:meth:`vertex_half_edges` for one vertex, without numpy's per-call overhead."""
        idx = self._vertex_he
        if idx is not None and len(idx) >= self.n_vertices:
            h = int(idx[v])
            if 0 <= h < len(self.he_origin) and self.he_origin[h] == v:
                return h
        return int(self.vertex_half_edges([v])[0])

    def index_vertex(self, v: int, h: int) -> None:
        """Record that half-edge h leaves vertex v (the topology primitives call this for
        the vertices they renumber or create; :meth:`vertex_half_edges`)."""
        from t1taichi.mesh.topology import _append

        idx = self._vertex_he
        if idx is None:
            return
        if v >= len(idx):
            idx = self._vertex_he = _append(idx, np.full(v + 1 - len(idx), -1))
        idx[v] = h

    def _outgoing_all(self) -> np.ndarray:
        nv, org = self.n_vertices, self.he_origin
        deg = np.bincount(org, minlength=nv)
        if deg.max(initial=0) > 4:
            v = int(np.argmax(deg))
            raise MeshError(f"vertex {v} has degree {deg[v]} > 4")
        # start at the outgoing half-edge with the smallest left cell (−1, the outside,
        # first): a function of the topology and the cell ids only, which never change, so
        # the gather order does not depend on how junctions happen to be numbered (packed
        # ensembles reproduce lone runs bit for bit)
        order = np.lexsort((self.he_face, org))
        starts = np.searchsorted(org[order], np.arange(nv))
        cur = order[np.minimum(starts, max(len(org) - 1, 0))]
        out = np.full((nv, 4), -1, np.int32)
        nxt = self.he_next
        for j in range(4):
            live = j < deg
            out[live, j] = cur[live]
            # next(twin(h)) is the next outgoing half-edge clockwise (no prev array needed)
            cur = np.where(live, nxt[cur ^ 1], cur)
        # the walk above went clockwise: reverse each row after its first entry
        for k, (a, b) in ((3, (1, 2)), (4, (1, 3))):
            rows = deg == k
            out[rows, a], out[rows, b] = out[rows, b].copy(), out[rows, a].copy()
        return out

    def _outgoing_local(self, vertices) -> np.ndarray:
        h0 = self.vertex_half_edges(vertices)
        n = len(h0)
        cw = np.full((n, 5), -1, np.int64)  # a fifth arm: degree > 4
        cur, live = h0.copy(), h0 >= 0
        for j in range(5):
            cw[live, j] = cur[live]
            cur = np.where(live, self.he_next[np.maximum(cur, 0) ^ 1], cur)
            live &= cur != h0
        if np.any(cw[:, 4] >= 0):
            v = int(np.asarray(vertices).reshape(-1)[np.argmax(cw[:, 4] >= 0)])
            raise MeshError(f"vertex {v} has degree > 4")
        cw = cw[:, :4]
        d = (cw >= 0).sum(axis=1)
        # the first row entry: the smallest left cell (then the smallest half-edge), as in
        # the whole-mesh gather; then counter-clockwise, the walk's order reversed
        key = np.where(cw >= 0, self.he_face[np.maximum(cw, 0)].astype(np.int64) * (1 << 33)
                       + cw, np.iinfo(np.int64).max)
        start = np.argmin(key, axis=1)
        m = np.arange(4)
        col = (start[:, None] - m) % np.maximum(d, 1)[:, None]
        out = np.take_along_axis(cw, col, axis=1).astype(np.int32)
        out[m[None, :] >= d[:, None]] = -1
        return out

    # --- checks ---------------------------------------------------------------------------
    def validate(self, unfolded: bool = False) -> None:
        """Check every invariant; raise :class:`MeshError` naming the offender.

        With ``unfolded=True`` also check that no junction has crossed another: the corners
        of the faces around every vertex (the outside's included) add up to 360°.

        Checked: array shapes; twin symmetry (a junction's half-edges run opposite ways
        between two distinct vertices, at most one side outside); next pointers form a
        permutation whose cycles have a single face each; each cell is one cycle starting at
        ``cell_he``, has at least 3 sides and positive (CCW) area; one outside cycle per
        disc-shaped patch, i.e. as many as the Euler characteristic (1 for one patch, n for an
        ensemble of n packed copies); each vertex is used, has degree 2–4 (2 only on the
        boundary) and sees each face at most once; myosin 0 on outside half-edges; finite
        data.
        """
        nv, nh, nc = self.n_vertices, len(self.he_origin), self.n_cells
        if nh % 2:
            raise MeshError(f"{nh} half-edges: half-edges come in pairs")
        for name, arr, n in (("he_face", self.he_face, nh), ("he_next", self.he_next, nh),
                             ("l0", self.l0, nh // 2), ("myosin", self.myosin, nh),
                             ("cell_type", self.cell_type, nc),
                             ("vertex_pull", self.vertex_pull, nv)):
            if arr.shape != (n,):
                raise MeshError(f"{name} has shape {arr.shape}, expected ({n},)")
        if self.x.shape != (nv, 2) or not np.all(np.isfinite(self.x)):
            bad = np.flatnonzero(~np.isfinite(self.x).all(axis=1))
            raise MeshError(f"vertex {int(bad[0]) if len(bad) else '?'} has a non-finite "
                            "position")
        if self.he_origin.min() < 0 or self.he_origin.max() >= nv:
            h = int(np.flatnonzero((self.he_origin < 0) | (self.he_origin >= nv))[0])
            raise MeshError(f"half-edge {h} starts at vertex {self.he_origin[h]}, which does "
                            "not exist")
        dest = self.he_dest()
        loop = np.flatnonzero(self.he_origin == dest)
        if len(loop):
            raise MeshError(f"junction {loop[0] // 2} starts and ends at vertex "
                            f"{self.he_origin[loop[0]]}")
        both_out = (self.he_face.reshape(-1, 2) < 0).all(axis=1)
        if np.any(both_out):
            raise MeshError(f"junction {int(np.flatnonzero(both_out)[0])} has the outside on "
                            "both sides")
        if self.he_face.max() >= nc or self.he_face.min() < -1:
            h = int(np.flatnonzero((self.he_face >= nc) | (self.he_face < -1))[0])
            raise MeshError(f"half-edge {h} has face {self.he_face[h]}, which does not exist")
        nxt = self.he_next
        if nxt.min() < 0 or nxt.max() >= nh or len(np.unique(nxt)) != nh:
            raise MeshError("he_next is not a permutation of the half-edges")
        bad = np.flatnonzero(self.he_origin[nxt] != dest)
        if len(bad):
            h = int(bad[0])
            raise MeshError(f"half-edge {h} ends at vertex {dest[h]} but its next starts at "
                            f"{self.he_origin[nxt[h]]}")
        bad = np.flatnonzero(self.he_face[nxt] != self.he_face)
        if len(bad):
            h = int(bad[0])
            raise MeshError(f"half-edge {h} (face {self.he_face[h]}) is followed by one of "
                            f"face {self.he_face[nxt[h]]}")
        # label each next-cycle by its smallest half-edge (pointer doubling)
        label = np.arange(nh)
        jump = nxt.astype(np.int64)
        for _ in range(int(np.ceil(np.log2(max(nh, 2)))) + 1):
            label = np.minimum(label, label[jump])
            jump = jump[jump]
        faces = self.he_face
        n_cycles = np.bincount(np.unique(np.stack([faces + 1, label]), axis=1)[0],
                               minlength=nc + 1)
        if np.any(n_cycles[1:] != 1):
            c = int(np.flatnonzero(n_cycles[1:] != 1)[0])
            raise MeshError(f"cell {c} is {n_cycles[c + 1]} separate cycles")
        if self.cell_he.min() < 0 or self.cell_he.max() >= nh or np.any(
                self.he_face[self.cell_he] != np.arange(nc)):
            c = int(np.flatnonzero((self.cell_he < 0) | (self.cell_he >= nh) |
                                   (self.he_face[np.clip(self.cell_he, 0, nh - 1)]
                                    != np.arange(nc)))[0])
            raise MeshError(f"cell_he of cell {c} is not one of its half-edges")
        ns = self.cell_nsides()
        if np.any(ns < 3):
            c = int(np.flatnonzero(ns < 3)[0])
            raise MeshError(f"cell {c} has {ns[c]} sides: a cell needs at least 3")
        area = self.cell_areas()
        if np.any(~(area > 0)):
            c = int(np.flatnonzero(~(area > 0))[0])
            raise MeshError(f"cell {c} has area {area[c]:.3g} <= 0: it is inverted or not "
                            "counter-clockwise")
        deg = self.vertex_degree()
        if np.any(deg == 0):
            raise MeshError(f"vertex {int(np.flatnonzero(deg == 0)[0])} is not used by any "
                            "junction (dangling)")
        bnd = self.vertex_boundary()
        bad = np.flatnonzero((deg > 4) | (deg < 2) | ((deg == 2) & ~bnd))
        if len(bad):
            v = int(bad[0])
            raise MeshError(f"vertex {v} has degree {deg[v]}"
                            + (" inside the patch" if not bnd[v] else "")
                            + ": expected 3 (4 while four-fold) inside, 2-3 on the boundary")
        pair = np.unique(self.he_origin.astype(np.int64) * (nc + 1) + (self.he_face + 1))
        if len(pair) != nh:
            o = self.he_origin.astype(np.int64) * (nc + 1) + (self.he_face + 1)
            srt = np.sort(o)
            dup = srt[np.flatnonzero(srt[1:] == srt[:-1])[0]]
            v, f = divmod(int(dup), nc + 1)
            raise MeshError(f"vertex {v} touches {'the outside' if f == 0 else f'cell {f - 1}'}"
                            " twice (pinched)")
        chi = self.euler_characteristic()
        if n_cycles[0] != chi:
            # each disc-shaped patch has χ = 1 and one outside loop (several patches are an
            # ensemble packed in one mesh); a hole adds a loop without adding to χ
            raise MeshError(f"the outside is {n_cycles[0]} separate loops but V - E + C = "
                            f"{chi}: the patch has a hole or is not disc-shaped")
        if np.any(self.myosin[self.he_face < 0] != 0):
            h = int(np.flatnonzero((self.he_face < 0) & (self.myosin != 0))[0])
            raise MeshError(f"half-edge {h} faces the outside but carries myosin "
                            f"{self.myosin[h]}")
        if not (np.all(np.isfinite(self.l0)) and np.all(np.isfinite(self.myosin))):
            raise MeshError("l0 or myosin holds non-finite values")
        if unfolded:
            folded = self.folded_vertices()
            if len(folded):
                raise MeshError(f"the mesh is folded at vertex {folded[0]} ({len(folded)} "
                                "vertices whose corners do not add up to 360°)")

    def folded_vertices(self) -> np.ndarray:
        """Vertices whose face corners (the turn from each outgoing half-edge to the next one
        counter-clockwise) do not add up to 2π within 1e-6: where junctions have crossed."""
        o = self.he_origin
        d = self.x[self.he_dest()] - self.x[o]
        dn = d[self.he_prev() ^ 1]
        turn = np.arctan2(d[:, 0] * dn[:, 1] - d[:, 1] * dn[:, 0],
                          np.einsum("ij,ij->i", d, dn))
        turn[turn <= 0] += 2 * np.pi
        total = np.bincount(o, turn, minlength=self.n_vertices)
        return np.flatnonzero(np.abs(total - 2 * np.pi) > 1e-6)

    def __repr__(self) -> str:
        return (f"Tissue({self.n_cells} cells, {self.n_edges} junctions, {self.n_vertices} "
                "vertices)")
