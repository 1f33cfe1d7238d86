"""The host-side half-edge mesh of a finite open patch of cells (docs/MESH.md, SPEC §2-§3).

Junction (edge) ``e`` owns half-edges ``2e`` and ``2e + 1``; ``twin(h) = h ^ 1``.  Every
half-edge has the cell on its left in ``he_face`` (−1 for the outside pseudo-cell).  Cells run
counter-clockwise through ``he_next``; the outside loop is linked the same way (the outside on
its left, so it runs clockwise around the patch).  Element counts stay compact: the topology
primitives remove an element by moving the last one into its slot.

Around a vertex, ``he_next[h ^ 1]`` is the next outgoing half-edge clockwise from ``h`` (the
outside loop's links make this hold on the boundary too); the primitives use this to work in
O(degree) without scanning the arrays, so one T1 costs the same at 10² and 10⁶ cells.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from t1taichi.mesh.errors import MeshError

__all__ = [
    "ACTIVE",
    "BUFFER",
    "CELL_TYPE_NAMES",
    "PASSIVE",
    "CollapseResult",
    "MeshError",
    "SplitResult",
    "Tissue",
    "collapse_edge",
    "fourfold_arms",
    "pairing_cells",
    "split_vertex",
]

PASSIVE, BUFFER, ACTIVE = 0, 1, 2
CELL_TYPE_NAMES = ("passive", "buffer", "active")

_MAX_RING = 64  # a rotation longer than this means corrupt next pointers


def _names(idx, what: str, limit: int = 5) -> str:
    """'cell 3' or 'cells 3, 8, 9 (and 4 more)' for error messages."""
    idx = [int(i) for i in np.atleast_1d(idx)]
    if len(idx) == 1:
        return f"{what} {idx[0]}"
    more = f" (and {len(idx) - limit} more)" if len(idx) > limit else ""
    return f"{what}s {', '.join(map(str, idx[:limit]))}{more}"


def _cycle_labels(perm: np.ndarray) -> np.ndarray:
    """Label every element of a permutation by the smallest element of its cycle.

    Pointer doubling: after k rounds each label is the minimum over the next 2^k elements of
    its cycle; a round that changes nothing means every cycle is covered.
    """
    label = np.arange(len(perm), dtype=np.int64)
    jump = perm.astype(np.int64)
    while True:
        new = np.minimum(label, label[jump])
        if np.array_equal(new, label):
            return label
        label = new
        jump = jump[jump]


def _with_room(buf: np.ndarray, n: int) -> np.ndarray:
    """``buf`` if it holds n rows, else a copy with room for max(n, 2 len) rows."""
    if len(buf) >= n:
        return buf
    new = np.zeros((max(n, 2 * len(buf)),) + buf.shape[1:], buf.dtype)
    new[: len(buf)] = buf
    return new


class _Rows:
    """A live-row view of an over-allocated buffer; assigning copies into it.

    ``tissue.x`` is ``tissue._x[:n_vertices]``: a C-contiguous view, valid until the next
    topology change (re-read it after a primitive).  ``tissue.x = values`` copies values of
    the same shape in; counts change only through the constructors and primitives.
    """

    def __init__(self, kind: str):
        self.kind = kind  # "v" vertex, "h" half-edge, "e" junction, "c" cell rows

    def __set_name__(self, owner, name):
        self.name = name
        self.buf = "_" + name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        return getattr(obj, self.buf)[: obj._rows(self.kind)]

    def __set__(self, obj, value):
        view = self.__get__(obj)
        value = np.asarray(value)
        if value.shape != view.shape:
            raise ValueError(f"{self.name} must have shape {view.shape}, got {value.shape}")
        view[...] = value


class Tissue:
    """A patch of polygonal cells stored as half-edge arrays (see the module docstring).

    Build one with :meth:`from_polygons`, :meth:`from_arrays` or a builder
    (:func:`~t1taichi.mesh.builders.hexagonal_patch`,
    :func:`~t1taichi.mesh.builders.random_patch`); change its topology only with
    :func:`collapse_edge` and :func:`split_vertex`.

    Attributes
    ----------
    x : (V, 2) float64
        Vertex positions, units of a.
    he_origin : (2E,) int32
        Origin vertex of each half-edge.
    he_face : (2E,) int32
        Cell on the left of each half-edge, −1 for the outside.
    he_next : (2E,) int32
        Next half-edge counter-clockwise around its cell (clockwise around the patch for
        the outside loop).
    cell_he : (C,) int32
        First half-edge of each cell: its cycle, and every per-cell sum, starts there.
    cell_type : (C,) int8
        ``PASSIVE`` (0), ``BUFFER`` (1) or ``ACTIVE`` (2).
    vertex_pull : (V,) int8
        −1 pulled to the left, +1 to the right, 0 not pulled.
    l0 : (E,) float64
        Rest length of each junction, units of a.
    myosin : (2E,) float64
        Myosin of each junction on the side of cell ``he_face[h]``; 0 on outside half-edges.
    dirty_vertices, dirty_edges, dirty_cells : set of int
        Rows touched by topology primitives since :meth:`clear_dirty`, in current numbering:
        every element whose index moved, whose connectivity (origin, next, face, outgoing
        list, neighbour ids) changed or whose cell cycle changed.

    Notes
    -----
    The array attributes are views of over-allocated buffers (so that a split appends in
    O(1)); they are C-contiguous and writable.  Re-read them after a topology change, and
    write topology arrays only to build a test case: the primitives keep them consistent.
    """

    x = _Rows("v")
    vertex_pull = _Rows("v")
    he_origin = _Rows("h")
    he_face = _Rows("h")
    he_next = _Rows("h")
    myosin = _Rows("h")
    l0 = _Rows("e")
    cell_he = _Rows("c")
    cell_type = _Rows("c")

    def __init__(self, x, he_origin, he_face, he_next, cell_he, cell_type, vertex_pull, l0,
                 myosin, *, validate: bool = True):
        """Wrap raw half-edge arrays (shapes as in the class docstring).

        Parameters
        ----------
        validate : bool
            Run :meth:`validate` (the constructors and :meth:`copy` skip it when the arrays
            are known to be consistent).
        """
        x = np.ascontiguousarray(x, np.float64)
        he_origin = np.ascontiguousarray(he_origin, np.int32)
        if x.ndim != 2 or x.shape[1:] != (2,):
            raise MeshError(f"x must be a (V, 2) array, got shape {x.shape}")
        if he_origin.ndim != 1 or len(he_origin) % 2:
            raise MeshError(f"he_origin must hold an even number of half-edges, got shape "
                            f"{he_origin.shape}")
        self._nv, self._ne = len(x), len(he_origin) // 2
        self._nc = len(np.asarray(cell_he))
        self._x = x.copy()
        self._vertex_pull = np.array(vertex_pull, np.int8).reshape(-1)
        self._he_origin = he_origin.copy()
        self._he_face = np.array(he_face, np.int32).reshape(-1)
        self._he_next = np.array(he_next, np.int32).reshape(-1)
        self._myosin = np.array(myosin, np.float64).reshape(-1)
        self._l0 = np.array(l0, np.float64).reshape(-1)
        self._cell_he = np.array(cell_he, np.int32).reshape(-1)
        self._cell_type = np.array(cell_type, np.int8).reshape(-1)
        for name, n in (("vertex_pull", self._nv), ("he_face", 2 * self._ne),
                        ("he_next", 2 * self._ne), ("myosin", 2 * self._ne),
                        ("l0", self._ne), ("cell_type", self._nc)):
            if len(getattr(self, "_" + name)) != n:
                raise MeshError(f"{name} has {len(getattr(self, '_' + name))} entries, "
                                f"expected {n}")
        self._vhe = np.zeros(0, np.int32)  # one outgoing half-edge per vertex (cache)
        self.clear_dirty()
        if validate:
            self.validate()

    def _rows(self, kind: str) -> int:
        return {"v": self._nv, "h": 2 * self._ne, "e": self._ne, "c": self._nc}[kind]

    # --- construction ---------------------------------------------------------------------
    @classmethod
    def from_polygons(cls, x, cells, cell_type=None, vertex_pull=None, m_init: float = 0.5,
                      *, offsets=None) -> Tissue:
        """Build a tissue from vertex positions and counter-clockwise cell polygons.

        Junctions are numbered in the order they first appear when the cells are walked in
        order; half-edge ``2e`` lies in the first cell that has junction ``e`` and, on the
        boundary, ``2e + 1`` is the outside half-edge.  Cell ``c``'s cycle starts at its
        first listed vertex.  ``l0`` is set to the junction lengths and ``myosin`` to
        ``m_init`` on every half-edge of a real cell.

        Parameters
        ----------
        x : (V, 2) array_like of float
            Vertex positions, units of a.
        cells : sequence of sequences of int, (C, k) array of int, or flat index array
            Each cell's vertex indices, counter-clockwise.  With ``offsets``, the flat
            concatenation of all cells.
        cell_type : (C,) array_like of int or of str, optional
            ``PASSIVE``/``BUFFER``/``ACTIVE`` or their names; default all passive.
        vertex_pull : (V,) array_like of int, optional
            −1, 0 or +1 per vertex; default none pulled.
        m_init : float
            Initial myosin on every half-edge of a real cell.
        offsets : (C + 1,) array_like of int, optional
            CSR offsets into ``cells`` (cell ``c`` is ``cells[offsets[c]:offsets[c+1]]``).

        Returns
        -------
        Tissue

        Raises
        ------
        MeshError
            Naming the cell or vertex that is wrong: fewer than 3 vertices, a vertex index
            out of range or listed twice, a clockwise or zero-area cell, a junction shared
            by more than two cells or run through twice in the same direction, an unused
            vertex, a vertex where the boundary touches itself, and whatever
            :meth:`validate` finds.

        Examples
        --------
        >>> t = Tissue.from_polygons([[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1]],
        ...                          [[0, 1, 4, 5], [1, 2, 3, 4]])
        >>> t.n_cells, t.n_edges, t.n_vertices, t.euler_characteristic()
        (2, 7, 6, 1)
        """
        x = np.ascontiguousarray(x, np.float64)
        if x.ndim != 2 or x.shape[1:] != (2,) or not np.all(np.isfinite(x)):
            raise MeshError(f"vertex positions must be a finite (V, 2) array, got shape "
                            f"{x.shape}")
        offs, verts = _cells_csr(cells, offsets)
        nv, nc = len(x), len(offs) - 1
        ns = np.diff(offs)
        if nc == 0:
            raise MeshError("a tissue needs at least one cell")
        if np.any(ns < 3):
            c = np.flatnonzero(ns < 3)
            raise MeshError(f"{_names(c, 'cell')} has {ns[c[0]]} vertices: a cell needs at "
                            "least 3")
        bad = np.flatnonzero((verts < 0) | (verts >= nv))
        if len(bad):
            c = int(np.searchsorted(offs, bad[0], side="right") - 1)
            raise MeshError(f"cell {c} refers to vertex {verts[bad[0]]}, but there are {nv} "
                            "vertices")
        face = np.repeat(np.arange(nc, dtype=np.int64), ns)
        srt = np.sort(face * nv + verts)
        dup = np.flatnonzero(srt[1:] == srt[:-1])
        if len(dup):
            c, v = divmod(int(srt[dup[0]]), nv)
            raise MeshError(f"cell {c} lists vertex {v} twice")
        nxt = np.arange(1, len(verts) + 1)
        nxt[offs[1:] - 1] = offs[:-1]
        area = _polygon_areas(x, face, verts, verts[nxt], offs, nc)
        if np.any(~(area > 0)):
            c = np.flatnonzero(~(area > 0))
            how = "clockwise" if area[c[0]] < 0 else "degenerate"
            raise MeshError(f"{_names(c, 'cell')} has signed area {area[c[0]]:.3g} <= 0 "
                            f"({how}): cell vertices must be counter-clockwise")
        used = np.bincount(verts, minlength=nv)
        if np.any(used == 0):
            raise MeshError(f"{_names(np.flatnonzero(used == 0), 'vertex')} is not used by "
                            "any cell (dangling)")
        a, b = verts, verts[nxt]
        key = np.minimum(a, b) * nv + np.maximum(a, b)
        uniq, first, inverse, counts = np.unique(key, return_index=True, return_inverse=True,
                                                 return_counts=True)
        if np.any(counts > 2):
            g = int(np.flatnonzero(counts > 2)[0])
            u, w = divmod(int(uniq[g]), nv)
            owners = np.sort(face[inverse == g])
            raise MeshError(f"the junction between vertices {u} and {w} is shared by "
                            f"{counts[g]} cells ({', '.join(map(str, owners))}); at most 2 "
                            "may share one")
        # number junctions by first appearance; the first occurrence becomes half-edge 2e
        perm = np.argsort(first, kind="stable")  # junction r is unique key perm[r]
        rank = np.empty(len(uniq), np.int64)
        rank[perm] = np.arange(len(uniq))
        edge = rank[inverse]
        is_first = np.arange(len(verts)) == first[inverse]
        he = 2 * edge + ~is_first
        ne = len(uniq)
        he_origin = np.full(2 * ne, -1, np.int64)
        he_origin[he] = a
        twice = np.flatnonzero(~is_first)
        same = twice[a[twice] == a[first[inverse[twice]]]]
        if len(same):
            i = int(same[0])
            j = int(first[inverse[i]])
            raise MeshError(f"cells {face[j]} and {face[i]} run through the junction "
                            f"{a[i]}-{b[i]} in the same direction: one of them is not "
                            "counter-clockwise, or they overlap")
        he_face = np.full(2 * ne, -1, np.int64)
        he_face[he] = face
        he_next = np.full(2 * ne, -1, np.int64)
        he_next[he] = he[nxt]
        single = np.flatnonzero(counts[perm] == 1)  # boundary junctions
        outside = 2 * single + 1
        he_origin[outside] = b[first[perm[single]]]
        _link_outside(he_origin, he_next, outside, nv)
        cell_he = he[offs[:-1]]
        return cls._finish(x, he_origin, he_face, he_next, cell_he, cell_type, vertex_pull,
                           None, m_init, None)

    @classmethod
    def from_arrays(cls, x, edge_vertices, edge_cells, cell_offsets, cell_vertices, cell_type,
                    vertex_pull, l0, myosin_per_edge) -> Tissue:
        """Rebuild exactly the tissue these arrays were taken from.

        The inverse of :meth:`to_arrays`: same junction and half-edge numbering, same
        ``cell_he`` starts, same next pointers (they follow from the cell cycles and, for
        the outside loop, from the topology), so a run resumed from a file continues bit
        for bit.

        Parameters
        ----------
        x : (V, 2) float
            Vertex positions, units of a.
        edge_vertices : (E, 2) int
            Origins of half-edges ``2e`` and ``2e + 1``.
        edge_cells : (E, 2) int
            Left cells of half-edges ``2e`` and ``2e + 1`` (−1 outside).
        cell_offsets : (C + 1,) int
            CSR offsets of the cells' vertex lists.
        cell_vertices : (sum of sides,) int
            Each cell's vertices counter-clockwise, starting at the origin of ``cell_he``.
        cell_type : (C,) int
        vertex_pull : (V,) int
        l0 : (E,) float
        myosin_per_edge : (E, 2) float
            Myosin of half-edges ``2e`` and ``2e + 1``.

        Returns
        -------
        Tissue

        Raises
        ------
        MeshError
            If the arrays do not describe one consistent mesh.
        """
        x = np.ascontiguousarray(x, np.float64)
        ev = np.asarray(edge_vertices, np.int64).reshape(-1, 2)
        ec = np.asarray(edge_cells, np.int64).reshape(-1, 2)
        offs = np.asarray(cell_offsets, np.int64)
        cv = np.asarray(cell_vertices, np.int64)
        nv, ne, nc = len(x), len(ev), len(offs) - 1
        if ec.shape != (ne, 2):
            raise MeshError(f"edge_cells has shape {ec.shape}, expected ({ne}, 2)")
        if nc < 1 or offs[0] != 0 or offs[-1] != len(cv) or np.any(np.diff(offs) < 3):
            raise MeshError("cell_offsets must start at 0, end at len(cell_vertices) and "
                            "give every cell at least 3 vertices")
        if ev.min(initial=0) < 0 or ev.max(initial=0) >= nv or cv.min() < 0 or cv.max() >= nv:
            raise MeshError(f"a vertex index is outside 0..{nv - 1}")
        if ec.min(initial=0) < -1 or ec.max(initial=0) >= nc:
            raise MeshError(f"a cell index in edge_cells is outside -1..{nc - 1}")
        he_origin = ev.reshape(-1)
        he_face = ec.reshape(-1)
        nh = 2 * ne
        face = np.repeat(np.arange(nc, dtype=np.int64), np.diff(offs))
        nxt = np.arange(1, len(cv) + 1)
        nxt[offs[1:] - 1] = offs[:-1]
        # the half-edge of each (cell, origin) pair: unique in a valid mesh
        real = np.flatnonzero(he_face >= 0)
        hkey = he_face[real] * nv + he_origin[real]
        order = np.argsort(hkey)
        sk = hkey[order]
        ckey = face * nv + cv
        pos = np.minimum(np.searchsorted(sk, ckey), max(len(sk) - 1, 0))
        he = real[order[pos]] if len(real) else np.zeros(0, np.int64)
        dest = he_origin[np.arange(nh) ^ 1]
        bad = (sk[pos] != ckey) | (dest[he] != cv[nxt])
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise MeshError(f"cell {face[i]}: no junction runs {cv[i]}->{cv[nxt[i]]} with the "
                            "cell on its left")
        if len(np.unique(he)) != len(real) or len(he) != len(real):
            raise MeshError("the cells' vertex lists do not cover each real half-edge once")
        he_next = np.full(nh, -1, np.int64)
        he_next[he] = he[nxt]
        _link_outside(he_origin, he_next, np.flatnonzero(he_face < 0), nv)
        return cls._finish(x, he_origin, he_face, he_next, he[offs[:-1]], cell_type,
                           vertex_pull, l0, None, myosin_per_edge)

    @classmethod
    def _finish(cls, x, he_origin, he_face, he_next, cell_he, cell_type, vertex_pull, l0,
                m_init, myosin) -> Tissue:
        nv, nh, nc = len(x), len(he_origin), len(cell_he)
        ctype = _cell_types(cell_type, nc)
        pull = np.zeros(nv, np.int8) if vertex_pull is None else np.asarray(vertex_pull)
        if pull.shape != (nv,):
            raise MeshError(f"vertex_pull has shape {pull.shape}, expected ({nv},)")
        if not np.all(np.isin(pull, (-1, 0, 1))):
            raise MeshError("vertex_pull values must be -1, 0 or +1")
        if l0 is None:
            d = x[he_origin[1::2]] - x[he_origin[0::2]]
            l0 = np.hypot(d[:, 0], d[:, 1])
        l0 = np.asarray(l0, np.float64)
        if l0.shape != (nh // 2,):
            raise MeshError(f"l0 has shape {l0.shape}, expected ({nh // 2},)")
        if myosin is None:
            myosin = np.where(he_face >= 0, float(m_init), 0.0)
        myosin = np.asarray(myosin, np.float64)
        if myosin.size != nh:
            raise MeshError(f"myosin has {myosin.size} values, expected {nh}")
        return cls(x, he_origin, he_face, he_next, cell_he, ctype, pull.astype(np.int8), l0,
                   myosin.reshape(-1))

    def to_arrays(self) -> dict:
        """The arrays :meth:`from_arrays` rebuilds this tissue from (copies).

        Returns
        -------
        dict
            ``x`` (V, 2), ``edge_vertices`` (E, 2), ``edge_cells`` (E, 2), ``cell_offsets``
            (C + 1,), ``cell_vertices``, ``cell_type`` (C,), ``vertex_pull`` (V,), ``l0``
            (E,), ``myosin_per_edge`` (E, 2).
        """
        offs, cv = self.cell_csr()
        return {"x": self.x.copy(), "edge_vertices": self.edge_vertices(),
                "edge_cells": self.edge_cells(), "cell_offsets": offs, "cell_vertices": cv,
                "cell_type": self.cell_type.copy(), "vertex_pull": self.vertex_pull.copy(),
                "l0": self.l0.copy(), "myosin_per_edge": self.myosin.reshape(-1, 2).copy()}

    def copy(self) -> Tissue:
        """A deep copy (dirty sets included)."""
        t = Tissue(self.x, self.he_origin, self.he_face, self.he_next, self.cell_he,
                   self.cell_type, self.vertex_pull, self.l0, self.myosin, validate=False)
        t.dirty_vertices = set(self.dirty_vertices)
        t.dirty_edges = set(self.dirty_edges)
        t.dirty_cells = set(self.dirty_cells)
        return t

    def clear_dirty(self) -> None:
        """Forget which rows the topology primitives touched."""
        self.dirty_vertices: set[int] = set()
        self.dirty_edges: set[int] = set()
        self.dirty_cells: set[int] = set()

    def __repr__(self) -> str:
        return (f"Tissue({self.n_cells} cells, {self.n_edges} junctions, {self.n_vertices} "
                "vertices)")

    # --- sizes and derived arrays (vectorised) --------------------------------------------
    @property
    def n_vertices(self) -> int:
        """Number of vertices V."""
        return self._nv

    @property
    def n_edges(self) -> int:
        """Number of junctions E (half-edges: 2E)."""
        return self._ne

    @property
    def n_cells(self) -> int:
        """Number of cells C (the outside not counted)."""
        return self._nc

    def he_dest(self) -> np.ndarray:
        """(2E,) int32: the vertex each half-edge points to (origin of its twin)."""
        o = self.he_origin
        return o[np.arange(len(o)) ^ 1]

    def he_prev(self) -> np.ndarray:
        """(2E,) int32: the previous half-edge in each cycle (inverse of ``he_next``)."""
        prev = np.empty(len(self.he_next), np.int32)
        prev[self.he_next] = np.arange(len(prev), dtype=np.int32)
        return prev

    def edge_vertices(self) -> np.ndarray:
        """(E, 2) int32: origins of half-edges ``2e`` and ``2e + 1``."""
        return self.he_origin.reshape(-1, 2).copy()

    def edge_cells(self) -> np.ndarray:
        """(E, 2) int32: left cells of half-edges ``2e`` and ``2e + 1`` (−1 outside)."""
        return self.he_face.reshape(-1, 2).copy()

    def edge_lengths(self) -> np.ndarray:
        """(E,) float64: junction lengths, units of a."""
        d = self.x[self.he_origin[1::2]] - self.x[self.he_origin[0::2]]
        return np.hypot(d[:, 0], d[:, 1])

    def edge_boundary(self) -> np.ndarray:
        """(E,) bool: the junction separates a cell from the outside."""
        return (self.he_face.reshape(-1, 2) < 0).any(axis=1)

    def vertex_degree(self) -> np.ndarray:
        """(V,) int64: number of junctions at each vertex."""
        return np.bincount(self.he_origin, minlength=self._nv)

    def vertex_boundary(self) -> np.ndarray:
        """(V,) bool: the vertex touches the outside."""
        b = np.zeros(self._nv, bool)
        b[self.he_origin[self.he_face < 0]] = True
        return b

    def cell_nsides(self) -> np.ndarray:
        """(C,) int64: number of junctions (= vertices) of each cell."""
        f = self.he_face
        return np.bincount(f[f >= 0], minlength=self._nc)

    def cell_hedges(self, max_sides: int | None = None) -> np.ndarray:
        """Each cell's half-edges, counter-clockwise from ``cell_he``.

        Parameters
        ----------
        max_sides : int, optional
            Row width; default the largest number of sides.

        Returns
        -------
        (C, max_sides) int32
            Padded with −1.

        Raises
        ------
        MeshError
            If a cell has more than ``max_sides`` sides.
        """
        ns = self.cell_nsides()
        width = int(ns.max()) if max_sides is None else int(max_sides)
        if ns.max() > width:
            c = np.flatnonzero(ns > width)
            raise MeshError(f"{_names(c, 'cell')} has {ns[c[0]]} sides, more than "
                            f"max_sides = {width}")
        out = np.full((self._nc, width), -1, np.int32)
        cur = self.cell_he.astype(np.int64)
        nxt = self.he_next
        for j in range(int(ns.max())):
            live = j < ns
            out[live, j] = cur[live]
            cur = nxt[cur]
        return out

    def cell_csr(self) -> tuple[np.ndarray, np.ndarray]:
        """Each cell's vertices counter-clockwise, starting at the origin of ``cell_he``.

        Returns
        -------
        cell_offsets : (C + 1,) int64
        cell_vertices : (sum of sides,) int32
        """
        hes = self.cell_hedges()
        mask = hes >= 0
        offs = np.zeros(self._nc + 1, np.int64)
        np.cumsum(mask.sum(axis=1), out=offs[1:])
        return offs, self.he_origin[hes[mask]].astype(np.int32)

    def _cell_geometry(self):
        """Per real half-edge: (face, p, q) with p, q its ends relative to the cell's first
        vertex (precise far from the origin)."""
        inner = np.flatnonzero(self.he_face >= 0)
        f = self.he_face[inner]
        ref = self.x[self.he_origin[self.cell_he]][f]
        p = self.x[self.he_origin[inner]] - ref
        q = self.x[self.he_origin[inner ^ 1]] - ref
        return f, p, q, ref

    def cell_areas(self) -> np.ndarray:
        """(C,) float64: signed cell areas (positive counter-clockwise), units of a²."""
        f, p, q, _ = self._cell_geometry()
        cross = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
        return 0.5 * np.bincount(f, cross, minlength=self._nc)

    def cell_perimeters(self) -> np.ndarray:
        """(C,) float64: cell perimeters, units of a."""
        f = self.he_face
        inner = f >= 0
        return np.bincount(f[inner], np.repeat(self.edge_lengths(), 2)[inner],
                           minlength=self._nc)

    def cell_centroids(self) -> np.ndarray:
        """(C, 2) float64: polygon centroids (centres of area), units of a."""
        f, p, q, ref = self._cell_geometry()
        cross = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
        a6 = 3.0 * np.bincount(f, cross, minlength=self._nc)
        cx = np.bincount(f, (p[:, 0] + q[:, 0]) * cross, minlength=self._nc)
        cy = np.bincount(f, (p[:, 1] + q[:, 1]) * cross, minlength=self._nc)
        return self.x[self.he_origin[self.cell_he]] + np.stack([cx, cy], axis=1) / a6[:, None]

    def euler_characteristic(self) -> int:
        """V − E + C (1 for a disc-shaped patch)."""
        return self._nv - self._ne + self._nc

    def vertex_outgoing(self) -> np.ndarray:
        """Outgoing half-edges of every vertex in counter-clockwise angular order.

        Each row starts at the vertex's smallest outgoing half-edge index, so it is a
        function of the half-edge arrays only (the same after a save and restore).

        Returns
        -------
        (V, 4) int32
            Padded with −1.

        Raises
        ------
        MeshError
            If a vertex has degree > 4.
        """
        nh = 2 * self._ne
        deg = self.vertex_degree()
        if deg.max(initial=0) > 4:
            raise MeshError(f"{_names(np.flatnonzero(deg > 4), 'vertex')} has degree "
                            f"{deg.max()} > 4")
        start = np.full(self._nv, nh, np.int64)
        np.minimum.at(start, self.he_origin, np.arange(nh))
        ccw = self.he_prev() ^ 1  # next outgoing half-edge counter-clockwise
        out = np.full((self._nv, 4), -1, np.int32)
        cur = start
        for j in range(4):
            live = j < deg
            out[live, j] = cur[live]
            cur = ccw[np.minimum(cur, nh - 1)]
        return out

    def vertex_outgoing_rows(self, vertices) -> np.ndarray:
        """Rows of :meth:`vertex_outgoing` for a few vertices, in O(degree) each.

        Parameters
        ----------
        vertices : (n,) array_like of int

        Returns
        -------
        (n, 4) int32
        """
        vs = np.atleast_1d(np.asarray(vertices, np.int64))
        out = np.full((len(vs), 4), -1, np.int32)
        for i, v in enumerate(vs):
            ring = self._ring_ccw(int(v))
            if len(ring) > 4:
                raise MeshError(f"vertex {v} has degree {len(ring)} > 4")
            out[i, : len(ring)] = ring
        return out

    # --- local topology (O(degree); used by the primitives) -------------------------------
    def _some_out(self, v: int) -> int:
        """One outgoing half-edge of v (from a cache that heals itself)."""
        if not 0 <= v < self._nv:
            raise MeshError(f"vertex {v} does not exist ({self._nv} vertices)")
        if len(self._vhe) >= self._nv:
            h = int(self._vhe[v])
            if 0 <= h < 2 * self._ne and self._he_origin[h] == v:
                return h
        vhe = np.full(max(self._nv, len(self._x)), -1, np.int32)
        vhe[self.he_origin] = np.arange(2 * self._ne, dtype=np.int32)
        self._vhe = vhe
        h = int(vhe[v])
        if h < 0:
            raise MeshError(f"vertex {v} has no junction")
        return h

    def _ring_cw(self, v: int) -> list[int]:
        """Outgoing half-edges of v clockwise, from an arbitrary one."""
        h0 = self._some_out(v)
        nxt = self._he_next
        ring = [h0]
        h = int(nxt[h0 ^ 1])
        while h != h0:
            ring.append(h)
            if len(ring) > _MAX_RING or self._he_origin[h] != v:
                raise MeshError(f"vertex {v}: the junctions around it do not form one ring "
                                "(corrupt next pointers)")
            h = int(nxt[h ^ 1])
        return ring

    def _ring_ccw(self, v: int) -> list[int]:
        """Outgoing half-edges of v counter-clockwise from the smallest index."""
        ring = self._ring_cw(v)
        ccw = [ring[0]] + ring[:0:-1]
        i = ccw.index(min(ccw))
        return ccw[i:] + ccw[:i]

    def _prev(self, h: int) -> int:
        """The half-edge before h in its cycle (found by rotating around its origin)."""
        nxt = self._he_next
        g = h
        for _ in range(_MAX_RING):
            n = int(nxt[g ^ 1])
            if n == h:
                return g ^ 1
            g = n
        raise MeshError(f"half-edge {h}: no predecessor found (corrupt next pointers)")

    def _cycle_len(self, h: int) -> int:
        nxt = self._he_next
        n, g = 1, int(nxt[h])
        while g != h:
            n += 1
            g = int(nxt[g])
        return n

    def _on_boundary(self, v: int) -> bool:
        return any(self._he_face[g] < 0 for g in self._ring_cw(v))

    def _touch(self, v: int) -> None:
        """Mark v, its junctions, their far ends and the cells around it dirty."""
        self.dirty_vertices.add(v)
        for g in self._ring_cw(v):
            self.dirty_edges.add(g >> 1)
            self.dirty_vertices.add(int(self._he_origin[g ^ 1]))
            for f in (self._he_face[g], self._he_face[g ^ 1]):
                if f >= 0:
                    self.dirty_cells.add(int(f))

    def _remove_edge(self, e: int) -> dict:
        """Move the last junction into slot e (whose half-edges nothing references)."""
        last = self._ne - 1
        moved = {}
        if e != last:
            src = (2 * last, 2 * last + 1)
            preds = [self._prev(s) for s in src]
            for s, p in zip(src, preds, strict=True):
                d = 2 * e + (s & 1)
                for buf in (self._he_origin, self._he_face, self._he_next, self._myosin):
                    buf[d] = buf[s]
                self._he_next[p if p not in src else 2 * e + (p & 1)] = d
                f = self._he_face[s]
                if f >= 0 and self._cell_he[f] == s:
                    self._cell_he[f] = d
                o = self._he_origin[s]
                if len(self._vhe) > o and self._vhe[o] == s:
                    self._vhe[o] = d
            self._l0[e] = self._l0[last]
            moved[last] = e
        self._ne -= 1
        return moved

    def _remove_vertex(self, w: int) -> dict:
        """Move the last vertex into slot w (which nothing references)."""
        last = self._nv - 1
        moved = {}
        if w != last:
            for g in self._ring_cw(last):
                self._he_origin[g] = w
            self._x[w] = self._x[last]
            self._vertex_pull[w] = self._vertex_pull[last]
            if len(self._vhe) > last:
                self._vhe[w] = self._vhe[last]
            moved[last] = w
        self._nv -= 1
        return moved

    def _grow(self, n_vertices: int, n_edges: int) -> None:
        self._x = _with_room(self._x, n_vertices)
        self._vertex_pull = _with_room(self._vertex_pull, n_vertices)
        self._vhe = _with_room(self._vhe, n_vertices)
        for name in ("_he_origin", "_he_face", "_he_next", "_myosin"):
            setattr(self, name, _with_room(getattr(self, name), 2 * n_edges))
        self._l0 = _with_room(self._l0, n_edges)

    # --- checks ---------------------------------------------------------------------------
    def validate(self) -> None:
        """Check every invariant of the mesh.

        Checked: array shapes and value ranges; half-edges of a junction join two distinct
        vertices, at most one of them outside, and a boundary junction has its real cell on
        ``2e``; ``he_next`` is a permutation consistent with the twins (each half-edge's
        next starts where it ends) and keeps the face; every cell is one cycle, starting at
        ``cell_he``, with at least 3 sides, no vertex twice and positive (CCW) area; the
        outside is exactly one loop; no two junctions join the same two vertices; every
        vertex is used, has degree 2-4 (2 only on the boundary), touches the outside at
        most once and its junctions form one ring whose corners add up to 360 degrees (the
        mesh is not folded); Euler characteristic V − E + C = 1; finite positions, l0 ≥ 0
        and myosin ≥ 0, myosin 0 on outside half-edges.

        Raises
        ------
        MeshError
            Naming the offending cell, vertex, junction or half-edge and what was expected.
        """
        nv, ne, nc = self._nv, self._ne, self._nc
        nh = 2 * ne
        o, f, nxt = (a.astype(np.int64) for a in (self.he_origin, self.he_face, self.he_next))
        x = self.x
        if nc < 1 or ne < 3:
            raise MeshError(f"a tissue needs at least one cell, got {nc} cells and {ne} "
                            "junctions")
        bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
        if len(bad):
            raise MeshError(f"{_names(bad, 'vertex')} has a non-finite position")
        for name, arr, lo, hi in (("he_origin", o, 0, nv - 1), ("he_face", f, -1, nc - 1),
                                  ("he_next", nxt, 0, nh - 1),
                                  ("cell_he", self.cell_he, 0, nh - 1)):
            bad = np.flatnonzero((arr < lo) | (arr > hi))
            if len(bad):
                raise MeshError(f"{name}[{bad[0]}] = {arr[bad[0]]} is outside {lo}..{hi}")
        ct = self.cell_type
        if not np.all((ct >= 0) & (ct < len(CELL_TYPE_NAMES))):
            c = np.flatnonzero((ct < 0) | (ct >= len(CELL_TYPE_NAMES)))
            raise MeshError(f"{_names(c, 'cell')} has type {ct[c[0]]}: expected 0 (passive), "
                            "1 (buffer) or 2 (active)")
        vp = self.vertex_pull
        if not np.all(np.abs(vp) <= 1):
            raise MeshError(f"{_names(np.flatnonzero(np.abs(vp) > 1), 'vertex')} has pull "
                            f"{vp[np.abs(vp) > 1][0]}: expected -1, 0 or +1")
        dest = o[np.arange(nh) ^ 1]
        bad = np.flatnonzero(o[0::2] == o[1::2])
        if len(bad):
            raise MeshError(f"{_names(bad, 'junction')} starts and ends at vertex "
                            f"{o[2 * bad[0]]}")
        fe = f.reshape(-1, 2)
        bad = np.flatnonzero(fe[:, 0] == fe[:, 1])
        if len(bad):
            side = "the outside" if fe[bad[0], 0] < 0 else f"cell {fe[bad[0], 0]}"
            raise MeshError(f"{_names(bad, 'junction')} has {side} on both sides")
        bad = np.flatnonzero(fe[:, 0] < 0)
        if len(bad):
            raise MeshError(f"{_names(bad, 'junction')} has the outside on half-edge 2e: a "
                            "boundary junction keeps its cell on 2e and the outside on 2e+1")
        if len(np.unique(nxt)) != nh:
            raise MeshError("he_next is not a permutation: some half-edge is the next of two "
                            "others")
        bad = np.flatnonzero(o[nxt] != dest)
        if len(bad):
            h = bad[0]
            raise MeshError(f"half-edge {h} (junction {h >> 1}) ends at vertex {dest[h]} but "
                            f"its next, {nxt[h]}, starts at vertex {o[nxt[h]]}")
        bad = np.flatnonzero(f[nxt] != f)
        if len(bad):
            h = bad[0]
            raise MeshError(f"half-edge {h} of face {f[h]} is followed by half-edge {nxt[h]} "
                            f"of face {f[nxt[h]]}")
        # cycles: each face (and the outside) must be exactly one cycle
        label = _cycle_labels(nxt)
        lo = np.full(nc + 1, nh, np.int64)
        hi = np.full(nc + 1, -1, np.int64)
        np.minimum.at(lo, f + 1, label)
        np.maximum.at(hi, f + 1, label)
        if lo[0] != hi[0]:
            n = len(np.unique(label[f < 0]))
            raise MeshError(f"the outside is {n} separate loops, expected one: the patch has "
                            "a hole or is not connected")
        ns = self.cell_nsides()
        bad = np.flatnonzero(ns == 0)
        if len(bad):
            raise MeshError(f"{_names(bad, 'cell')} has no half-edges")
        bad = np.flatnonzero(lo[1:] != hi[1:])
        if len(bad):
            raise MeshError(f"{_names(bad, 'cell')} is split into several cycles, expected "
                            "one")
        bad = np.flatnonzero(f[self.cell_he] != np.arange(nc))
        if len(bad):
            raise MeshError(f"cell_he of {_names(bad, 'cell')} is not one of its half-edges")
        bad = np.flatnonzero(ns < 3)
        if len(bad):
            raise MeshError(f"{_names(bad, 'cell')} has {ns[bad[0]]} sides: a cell needs at "
                            "least 3")
        key = np.sort(o * (nc + 1) + (f + 1))
        dup = np.flatnonzero(key[1:] == key[:-1])
        if len(dup):
            v, c = divmod(int(key[dup[0]]), nc + 1)
            where = "the outside" if c == 0 else f"cell {c - 1}"
            raise MeshError(f"vertex {v} touches {where} twice (a pinched cell or a boundary "
                            "that touches itself)")
        ekey = np.sort(np.minimum(o[0::2], o[1::2]) * nv + np.maximum(o[0::2], o[1::2]))
        dup = np.flatnonzero(ekey[1:] == ekey[:-1])
        if len(dup):
            u, w = divmod(int(ekey[dup[0]]), nv)
            raise MeshError(f"two junctions join vertices {u} and {w}")
        area = self.cell_areas()
        bad = np.flatnonzero(~(area > 0))
        if len(bad):
            raise MeshError(f"{_names(bad, 'cell')} has area {area[bad[0]]:.3g} <= 0: it is "
                            "inverted or not counter-clockwise")
        deg = np.bincount(o, minlength=nv)
        bad = np.flatnonzero(deg == 0)
        if len(bad):
            raise MeshError(f"{_names(bad, 'vertex')} is not used by any junction (dangling)")
        bnd = np.zeros(nv, bool)
        bnd[o[f < 0]] = True
        bad = np.flatnonzero((deg > 4) | (deg < 2) | ((deg == 2) & ~bnd))
        if len(bad):
            v = bad[0]
            where = "on the boundary" if bnd[v] else "inside the patch"
            raise MeshError(f"{_names(bad, 'vertex')} has degree {deg[v]} {where}: expected "
                            "3 (4 while four-fold) inside, 2 or 3 on the boundary")
        cw = nxt[np.arange(nh) ^ 1]  # next outgoing half-edge clockwise around the origin
        rlab = _cycle_labels(cw)
        lo = np.full(nv, nh, np.int64)
        hi = np.full(nv, -1, np.int64)
        np.minimum.at(lo, o, rlab)
        np.maximum.at(hi, o, rlab)
        bad = np.flatnonzero(lo != hi)
        if len(bad):
            raise MeshError(f"the junctions at {_names(bad, 'vertex')} form several rings, "
                            "expected one (non-manifold vertex)")
        d = x[dest] - x[o]
        dn = d[self.he_prev() ^ 1]
        turn = np.arctan2(d[:, 0] * dn[:, 1] - d[:, 1] * dn[:, 0],
                          d[:, 0] * dn[:, 0] + d[:, 1] * dn[:, 1])
        turn[turn <= 0] += 2 * np.pi
        total = np.bincount(o, turn, minlength=nv)
        bad = np.flatnonzero(np.abs(total - 2 * np.pi) > 1e-6)
        if len(bad):
            raise MeshError(f"the cells around {_names(bad, 'vertex')} overlap: their corners "
                            f"add up to {np.degrees(total[bad[0]]):.1f} degrees instead of 360 "
                            "(folded mesh or crossing junctions)")
        chi = self.euler_characteristic()
        if chi != 1:
            raise MeshError(f"Euler characteristic V - E + C = {chi}, expected 1 for a "
                            "disc-shaped patch")
        l0, m = self.l0, self.myosin
        bad = np.flatnonzero(~(np.isfinite(l0) & (l0 >= 0)))
        if len(bad):
            raise MeshError(f"{_names(bad, 'junction')} has l0 = {l0[bad[0]]}: expected a "
                            "finite value >= 0")
        bad = np.flatnonzero(~(np.isfinite(m) & (m >= 0)))
        if len(bad):
            raise MeshError(f"half-edge {bad[0]} (junction {bad[0] >> 1}) has myosin "
                            f"{m[bad[0]]}: expected a finite value >= 0")
        bad = np.flatnonzero((f < 0) & (m != 0))
        if len(bad):
            raise MeshError(f"half-edge {bad[0]} (junction {bad[0] >> 1}) faces the outside "
                            f"but carries myosin {m[bad[0]]}: expected 0")


# --- topology primitives (SPEC §3) ----------------------------------------------------------
@dataclass(frozen=True)
class CollapseResult:
    """What :func:`collapse_edge` did; indices are after renumbering.

    Attributes
    ----------
    vertex : int
        The four-fold vertex (at the junction's midpoint).
    cells_lost : (int, int)
        The cells that shared the junction: (left cell of ``2e``, left cell of ``2e + 1``).
    cells_end : (int, int)
        The cells at the junction's ends: the one at the origin of ``2e``, then the one at
        the origin of ``2e + 1``.
    l0 : float
        The junction's rest length.
    myosin_by_cell : dict of int to float
        Its myosin on the side of each cell of ``cells_lost``.
    angle : float
        Its orientation in [0, π) (direction of half-edge ``2e``, modulo π), radians.
    moved_edge : dict of int to int
        Old index → new index of the junction moved into the freed slot (empty if none).
    moved_vertex : dict of int to int
        Old index → new index of the vertex moved into the freed slot (empty if none).
    """

    vertex: int
    cells_lost: tuple
    cells_end: tuple
    l0: float
    myosin_by_cell: dict
    angle: float
    moved_edge: dict
    moved_vertex: dict


@dataclass(frozen=True)
class SplitResult:
    """What :func:`split_vertex` did.

    Attributes
    ----------
    edge : int
        The new junction (the last one); half-edge ``2e`` runs A → B, ``2e + 1`` B → A.
    vertex_a : int
        A (keeps the index of the four-fold vertex, carries arms k and k+1).
    vertex_b : int
        B (the new, last vertex, carries arms k+2 and k+3).
    cells_gained : (int, int)
        The cells the new junction separates (each gained a side): left cells of ``2e`` and
        ``2e + 1``.
    cells_other : (int, int)
        The two other cells of the four-fold vertex (at A only, at B only).  After a
        forward split these are the cells that lost the collapsed junction.
    angle : float
        Orientation of the new junction in [0, π), radians.
    """

    edge: int
    vertex_a: int
    vertex_b: int
    cells_gained: tuple
    cells_other: tuple
    angle: float


def collapse_edge(tissue: Tissue, e: int) -> CollapseResult:
    """Merge the two ends of interior junction ``e`` into a four-fold vertex (SPEC §3.1).

    The vertex lands at the junction's midpoint and keeps the index of the origin of
    half-edge ``2e``; the other end and junction ``e`` are removed (the last vertex and the
    last junction, with all their data, move into the freed slots).

    Parameters
    ----------
    tissue : Tissue
        Changed in place; the touched rows are added to its dirty sets.
    e : int
        The junction.

    Returns
    -------
    CollapseResult

    Raises
    ------
    MeshError
        And the tissue is unchanged, when the junction or one of its end vertices is on the
        boundary, an end does not have degree 3 (so no vertex of degree > 4 is formed), one
        of its two cells is a triangle, or one cell would touch the new vertex twice.

    Examples
    --------
    >>> from t1taichi.mesh import hexagonal_patch, hex_special_junctions
    >>> t = hexagonal_patch()
    >>> central, _ = hex_special_junctions(t)
    >>> res = collapse_edge(t, central)
    >>> int(t.vertex_degree()[res.vertex]), t.n_edges
    (4, 475)
    """
    t = tissue
    e = int(e)
    if not 0 <= e < t._ne:
        raise MeshError(f"junction {e} does not exist ({t._ne} junctions)")
    h, g = 2 * e, 2 * e + 1
    u, w = int(t._he_origin[h]), int(t._he_origin[g])
    fl, fr = int(t._he_face[h]), int(t._he_face[g])
    if fl < 0 or fr < 0:
        raise MeshError(f"junction {e} is on the boundary: boundary junctions never collapse")
    ring_u, ring_w = t._ring_cw(u), t._ring_cw(w)
    for v, ring in ((u, ring_u), (w, ring_w)):
        if any(t._he_face[q] < 0 for q in ring):
            raise MeshError(f"junction {e} ends at boundary vertex {v}: collapses touching "
                            "the boundary are not allowed")
    for v, ring in ((u, ring_u), (w, ring_w)):
        if len(ring) != 3:
            raise MeshError(f"junction {e} ends at vertex {v} of degree {len(ring)}: only "
                            "junctions between two three-fold vertices collapse (no vertex "
                            "of degree > 4 is formed)")
    for c, hc in ((fl, h), (fr, g)):
        if t._cycle_len(hc) <= 3:
            raise MeshError(f"junction {e}: cell {c} is a triangle and would be left with two "
                            "sides")
    hp, gp = t._prev(h), t._prev(g)
    hn, gn = int(t._he_next[h]), int(t._he_next[g])
    end_u, end_w = int(t._he_face[hp ^ 1]), int(t._he_face[gp ^ 1])
    around = [fl, end_u, fr, end_w]
    if len(set(around)) != 4:
        raise MeshError(f"junction {e}: cells {sorted(set(around))} would meet the new vertex "
                        "more than once")
    d = t._x[w] - t._x[u]
    angle = math.atan2(d[1], d[0]) % math.pi
    l0 = float(t._l0[e])
    by_cell = {fl: float(t._myosin[h]), fr: float(t._myosin[g])}
    # unlink the junction; w's other junctions now start at u, which moves to the midpoint
    for q in ring_w:
        if q != g:
            t._he_origin[q] = u
    t._he_next[hp] = hn
    t._he_next[gp] = gn
    if t._cell_he[fl] == h:
        t._cell_he[fl] = hn
    if t._cell_he[fr] == g:
        t._cell_he[fr] = gn
    t._x[u] = 0.5 * (t._x[u] + t._x[w])
    if len(t._vhe) > u:
        t._vhe[u] = gn
    moved_e = t._remove_edge(e)
    moved_v = t._remove_vertex(w)
    vertex = moved_v.get(u, u)
    t._touch(vertex)
    for new in moved_e.values():
        for s in (2 * new, 2 * new + 1):
            t._touch(int(t._he_origin[s]))
    for new in moved_v.values():
        t._touch(new)
    return CollapseResult(vertex=vertex, cells_lost=(fl, fr), cells_end=(end_u, end_w),
                          l0=l0, myosin_by_cell=by_cell, angle=angle, moved_edge=moved_e,
                          moved_vertex=moved_v)


def fourfold_arms(tissue: Tissue, v: int) -> np.ndarray:
    """The four outgoing half-edges of four-fold vertex ``v``.

    Parameters
    ----------
    tissue : Tissue
    v : int

    Returns
    -------
    (4,) int32
        Counter-clockwise from the smallest index (the row of
        :meth:`Tissue.vertex_outgoing`).  Pairing k in {0, 1} sends arms (k, k+1) to new
        vertex A and arms (k+2, k+3) (mod 4) to new vertex B.

    Raises
    ------
    MeshError
        If ``v`` does not have degree 4.
    """
    ring = tissue._ring_ccw(int(v))
    if len(ring) != 4:
        raise MeshError(f"vertex {v} has degree {len(ring)}: it is not four-fold")
    return np.array(ring, np.int32)


def pairing_cells(tissue: Tissue, v: int, k: int) -> tuple[tuple, tuple]:
    """The cells a split of four-fold vertex ``v`` with pairing ``k`` would separate.

    Parameters
    ----------
    tissue : Tissue
    v : int
        A four-fold vertex.
    k : int
        Pairing, 0 or 1 (see :func:`fourfold_arms`).

    Returns
    -------
    gaining : (int, int)
        The cells in the sectors between arms k+1 and k+2 and between arms k+3 and k: the
        new junction separates them.
    other : (int, int)
        The cells between arms k and k+1 (they stay at A) and k+2 and k+3 (at B).
    """
    if k not in (0, 1):
        raise MeshError(f"pairing {k} is not 0 or 1")
    arms = fourfold_arms(tissue, v)
    f = tissue._he_face[arms]
    return ((int(f[(k + 1) % 4]), int(f[(k + 3) % 4])), (int(f[k]), int(f[k + 2])))


def split_vertex(tissue: Tissue, v: int, k: int, direction, length: float, l0: float,
                 myosin_by_cell: dict) -> SplitResult:
    """Split four-fold vertex ``v`` into two three-fold ones joined by a new junction.

    With pairing ``k`` (see :func:`fourfold_arms`), A keeps the index ``v`` and arms k, k+1
    and moves to x_v + length/2 d̂; B, a new vertex appended at the end, takes arms k+2,
    k+3 and goes to x_v − length/2 d̂ (d̂ = ``direction`` normalised).  The new junction is
    appended too (SPEC §3.2).

    Parameters
    ----------
    tissue : Tissue
        Changed in place; the touched rows are added to its dirty sets.
    v : int
        An interior four-fold vertex.
    k : int
        Pairing, 0 or 1.
    direction : (2,) array_like of float
        Direction from B to A (any length > 0).
    length : float
        Length of the new junction, units of a.
    l0 : float
        Its rest length, units of a.
    myosin_by_cell : dict of int to float
        Its myosin on the side of each of the two cells it separates (exactly those two
        keys, see :func:`pairing_cells`).

    Returns
    -------
    SplitResult

    Raises
    ------
    MeshError
        And the tissue is unchanged, for a boundary vertex, a degree other than 4, a bad
        pairing, direction or length, or myosin given for other cells.
    """
    t = tissue
    v = int(v)
    if k not in (0, 1):
        raise MeshError(f"pairing {k} is not 0 or 1")
    if t._on_boundary(v):
        raise MeshError(f"vertex {v} is on the boundary: boundary vertices never split")
    arms = fourfold_arms(t, v)
    dvec = np.asarray(direction, np.float64).reshape(-1)
    norm = math.hypot(dvec[0], dvec[1]) if dvec.shape == (2,) else 0.0
    if not (math.isfinite(norm) and norm > 0):
        raise MeshError(f"split direction {direction!r} is not a finite non-zero 2-vector")
    if not (math.isfinite(length) and length > 0):
        raise MeshError(f"split length {length} is not a finite positive number")
    a0, a1, a2, a3 = (int(arms[(k + j) % 4]) for j in range(4))
    g1, g2 = int(t._he_face[a1]), int(t._he_face[a3])
    if g1 == g2:
        raise MeshError(f"vertex {v}, pairing {k}: both sides of the new junction would be "
                        f"cell {g1}")
    if set(myosin_by_cell) != {g1, g2}:
        raise MeshError(f"myosin_by_cell must give the two cells the new junction separates, "
                        f"{sorted((g1, g2))}; got {sorted(myosin_by_cell)}")
    dhat = dvec / norm
    e, b = t._ne, t._nv
    t._grow(b + 1, e + 1)
    na, nb = 2 * e, 2 * e + 1
    xv = t._x[v].copy()
    t._x[v] = xv + 0.5 * length * dhat
    t._x[b] = xv - 0.5 * length * dhat
    t._vertex_pull[b] = t._vertex_pull[v]
    t._he_origin[[na, nb]] = (v, b)
    t._he_face[[na, nb]] = (g2, g1)
    t._myosin[[na, nb]] = (float(myosin_by_cell[g2]), float(myosin_by_cell[g1]))
    t._l0[e] = float(l0)
    # cell g2 now runs (into A) -> A->B -> arm k+3; cell g1 (into B) -> B->A -> arm k+1
    t._he_next[a0 ^ 1] = na
    t._he_next[na] = a3
    t._he_next[a2 ^ 1] = nb
    t._he_next[nb] = a1
    t._he_origin[[a2, a3]] = b
    t._vhe[v], t._vhe[b] = a0, a2
    t._nv, t._ne = b + 1, e + 1
    t._touch(v)
    t._touch(b)
    return SplitResult(edge=e, vertex_a=v, vertex_b=b, cells_gained=(g2, g1),
                       cells_other=(int(t._he_face[a0]), int(t._he_face[a2])),
                       angle=math.atan2(dhat[1], dhat[0]) % math.pi)


# --- helpers for the constructors -----------------------------------------------------------
def _cells_csr(cells, offsets) -> tuple[np.ndarray, np.ndarray]:
    """(offsets (C+1,) int64, flat vertex indices int64) from any accepted cell input."""
    if offsets is not None:
        offs = np.asarray(offsets, np.int64).reshape(-1)
        verts = np.asarray(cells, np.int64).reshape(-1)
        if len(offs) < 1 or offs[0] != 0 or offs[-1] != len(verts) or np.any(np.diff(offs) < 0):
            raise MeshError("CSR offsets must start at 0, never decrease and end at the number "
                            f"of indices ({len(verts)})")
        return offs, verts
    if isinstance(cells, np.ndarray) and cells.ndim == 2:
        n, k = cells.shape
        return np.arange(0, n * k + 1, k, dtype=np.int64), cells.astype(np.int64).reshape(-1)
    lens = np.fromiter(map(len, cells), np.int64, count=len(cells))
    offs = np.zeros(len(lens) + 1, np.int64)
    np.cumsum(lens, out=offs[1:])
    flat = np.fromiter(itertools.chain.from_iterable(cells), np.int64, count=int(offs[-1]))
    return offs, flat


def _polygon_areas(x, face, a, b, offs, nc) -> np.ndarray:
    ref = x[a[offs[:-1]]][face]
    p, q = x[a] - ref, x[b] - ref
    return 0.5 * np.bincount(face, p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0], minlength=nc)


def _link_outside(he_origin, he_next, outside, nv) -> None:
    """Link the outside half-edges into the boundary loop (in place).

    Each boundary vertex must start exactly one outside half-edge; the next of an outside
    half-edge is the outside half-edge that starts where it ends.
    """
    if not len(outside):
        return
    o = he_origin[outside]
    cnt = np.bincount(o, minlength=nv)
    if np.any(cnt > 1):
        v = np.flatnonzero(cnt > 1)
        raise MeshError(f"{_names(v, 'vertex')}: the boundary passes through it {cnt[v[0]]} "
                        "times (non-manifold patch: cells touching only at a corner)")
    starts = np.full(nv, -1, np.int64)
    starts[o] = outside
    he_next[outside] = starts[he_origin[outside ^ 1]]


def _cell_types(cell_type, nc) -> np.ndarray:
    if cell_type is None:
        return np.full(nc, PASSIVE, np.int8)
    ct = np.asarray(cell_type)
    if ct.shape != (nc,):
        raise MeshError(f"cell_type has shape {ct.shape}, expected ({nc},)")
    if ct.dtype.kind in "US":
        unknown = sorted(set(ct.tolist()) - set(CELL_TYPE_NAMES))
        if unknown:
            raise MeshError(f"unknown cell type names {unknown}: expected {CELL_TYPE_NAMES}")
        return np.array([CELL_TYPE_NAMES.index(s) for s in ct.tolist()], np.int8)
    if not np.all((ct >= 0) & (ct < len(CELL_TYPE_NAMES))):
        raise MeshError(f"cell_type values must be 0 (passive), 1 (buffer) or 2 (active), got "
                        f"{sorted(set(ct.tolist()) - {0, 1, 2})}")
    return ct.astype(np.int8)
