"""Packed ensembles: n copies of a scene side by side in one mesh (SPEC §4, docs/SWEEPS.md).

The copies are disjoint patches of one :class:`~t1taichi.mesh.Tissue`, advanced together by
the same kernels; each has its own noise seed and its own pulled boundaries, and its results,
events and frames are read back per copy.  This module is the host side:

- :func:`pack` concatenates the copies' arrays (copy i's vertices, junctions and cells follow
  copy i − 1's) and returns the copy of every cell;
- :func:`unpack_frame`, :func:`unpack_tissue` and :func:`split_events` take one copy back out
  of a packed frame, tissue or event log, with the copy's own (local) cell ids;
- :func:`canonical_frame` renumbers a frame's vertices and junctions by topology alone, to
  compare a copy with a lone run after T1s (which renumber elements by swap-removal: cells are
  never renumbered, vertices and junctions are);
- :meth:`Ensemble.simulation` runs the packed mesh: ``Simulation(..., copies=(cell_copy,
  seeds))`` keys each junction's noise by its copy's seed and local cell ids, so copy i draws
  exactly the numbers a lone run with seed s_i draws; :func:`engine_inputs` and
  :func:`noise_keys` state that contract in numpy;
- :func:`copy_summaries` gives each copy's run summary.

Positions are not translated: the copies lie on top of each other in space.  Nothing in the
model couples elements that share no topology, and translating a copy would change the
rounding of every position (x + Δ is not exact), which rules out bit-for-bit equality with a
lone run.  :func:`layout_offsets` gives translations for display only.

Examples
--------
Packing and unpacking (no engine):

>>> from t1taichi.mesh import hexagonal_patch
>>> from t1taichi.sweep.ensemble import pack, unpack_tissue
>>> one = hexagonal_patch(n_columns=5, n_rows=5)
>>> packed, cell_copy, offsets = pack([one, one, one])
>>> one.n_cells, packed.n_cells, offsets.cells.tolist()
(23, 69, [0, 23, 46, 69])
>>> bool((unpack_tissue(packed, 1, cell_copy).x == one.x).all())
True

Four seeds of a scene as one simulation:

>>> from t1taichi.scenes import load_scene
>>> from t1taichi.sweep.ensemble import pack_scene, copy_summaries
>>> scene = load_scene("hex")
>>> ens = pack_scene(scene, seeds=[1, 2, 3, 4])
>>> sim = ens.simulation(scene)                          # doctest: +SKIP
>>> sim.run_protocol()                                   # doctest: +SKIP
>>> n_t1 = [s["n_t1"] for s in copy_summaries(sim, ens, scene)]  # doctest: +SKIP
>>> frames = [ens.unpack_frame(sim.snapshot(), i) for i in range(4)]  # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t1taichi.events import EVENT_DTYPE
from t1taichi.mesh import Tissue

__all__ = ["Offsets", "Ensemble", "pack", "pack_scene", "pack_cell_params", "unpack_frame",
           "unpack_tissue", "split_events", "canonical_frame", "check_packed",
           "engine_inputs", "noise_keys", "copy_summaries", "layout_offsets"]

#: Frame keys indexed by vertex, by junction and by cell (docs/FORMAT.md).
VERTEX_KEYS = ("x", "f_ext", "vertex_pull")
EDGE_KEYS = ("edge_vertices", "edge_cells", "l0", "myosin", "tension")
CELL_KEYS = ("cell_type",)
#: The frame key holding each cell's copy (docs/FORMAT.md).
CELL_COPY_KEY = "cell_copy"


@dataclass(frozen=True)
class Offsets:
    """Where each copy starts in the packed arrays (as packed, before any T1).

    Attributes
    ----------
    vertices, edges, cells : (K + 1,) int64
        Copy i owned vertices ``vertices[i]:vertices[i+1]``, and so on.  Cells keep these
        ranges for the whole run; vertices and junctions are renumbered by T1s.
    """

    vertices: np.ndarray
    edges: np.ndarray
    cells: np.ndarray

    @property
    def n_copies(self) -> int:
        """K."""
        return len(self.cells) - 1


def pack(tissues) -> tuple[Tissue, np.ndarray, Offsets]:
    """Pack tissues side by side into one tissue.

    Parameters
    ----------
    tissues : sequence of Tissue
        The copies (often the same tissue K times).  Each must be a valid patch.

    Returns
    -------
    tissue : Tissue
        The packed mesh: copy i's vertex, junction and cell indices shifted by the counts of
        copies 0 … i − 1, half-edge links, cycle starts, positions, types, pulled vertices,
        l0 and myosin carried over unchanged: K disc-shaped components, which
        :meth:`Tissue.validate` accepts (:func:`check_packed` also names the copy at
        fault).
    cell_copy : (C,) int32
        The copy of every cell.
    offsets : Offsets

    Raises
    ------
    ValueError
        With no tissue.
    """
    tissues = list(tissues)
    if not tissues:
        raise ValueError("pack() needs at least one tissue")
    nv = np.cumsum([0] + [t.n_vertices for t in tissues]).astype(np.int64)
    ne = np.cumsum([0] + [t.n_edges for t in tissues]).astype(np.int64)
    nc = np.cumsum([0] + [t.n_cells for t in tissues]).astype(np.int64)
    face = [np.where(t.he_face >= 0, t.he_face + nc[i], -1) for i, t in enumerate(tissues)]
    packed = Tissue(
        x=np.concatenate([t.x for t in tissues]),
        he_origin=np.concatenate([t.he_origin + nv[i] for i, t in enumerate(tissues)]),
        he_face=np.concatenate(face),
        he_next=np.concatenate([t.he_next + 2 * ne[i] for i, t in enumerate(tissues)]),
        cell_he=np.concatenate([t.cell_he + 2 * ne[i] for i, t in enumerate(tissues)]),
        cell_type=np.concatenate([t.cell_type for t in tissues]),
        vertex_pull=np.concatenate([t.vertex_pull for t in tissues]),
        l0=np.concatenate([t.l0 for t in tissues]),
        myosin=np.concatenate([t.myosin for t in tissues]))
    cell_copy = np.repeat(np.arange(len(tissues), dtype=np.int32), np.diff(nc))
    return packed, cell_copy, Offsets(vertices=nv, edges=ne, cells=nc)


def pack_cell_params(params, cell_counts) -> dict | None:
    """Concatenate per-cell parameter overrides (``Simulation(cell_params=...)``) of copies.

    Parameters
    ----------
    params : sequence of (dict of str to (C_i,) arrays, or None)
    cell_counts : sequence of int
        C_i of each copy.

    Returns
    -------
    dict or None
        None when no copy has overrides.

    Raises
    ------
    ValueError
        When the copies override different parameters.
    """
    params = list(params)
    if all(p is None for p in params):
        return None
    keys = {frozenset(p) for p in params if p is not None}
    if len(keys) != 1 or any(p is None for p in params):
        raise ValueError("every copy must override the same per-cell parameters")
    out = {}
    for name in next(iter(keys)):
        parts = []
        for p, n in zip(params, cell_counts, strict=True):
            a = np.asarray(p[name], np.float64)
            if a.shape != (n,):
                raise ValueError(f"cell_params[{name!r}] of a copy has shape {a.shape}, "
                                 f"expected ({n},)")
            parts.append(a)
        out[name] = np.concatenate(parts)
    return out


def _cell_range(cell_copy: np.ndarray, copy: int) -> tuple[int, int]:
    cells = np.flatnonzero(np.asarray(cell_copy) == copy)
    if len(cells) == 0:
        raise ValueError(f"copy {copy} has no cells (copies 0 to {int(np.max(cell_copy))})")
    c0, c1 = int(cells[0]), int(cells[-1]) + 1
    if len(cells) != c1 - c0:
        raise ValueError(f"the cells of copy {copy} are not one contiguous range: cell_copy "
                         "does not come from pack()")
    return c0, c1


def _cell_copy_of(frame, cell_copy):
    if cell_copy is None:
        cell_copy = frame.get(CELL_COPY_KEY) if hasattr(frame, "get") else None
    if cell_copy is None:
        raise ValueError(f"no cell copies: pass cell_copy= or use a frame with a "
                         f"{CELL_COPY_KEY!r} key")
    return np.asarray(cell_copy)


def _local_cells(c: np.ndarray, c0: int) -> np.ndarray:
    return np.where(c >= 0, c - c0, -1).astype(np.int32)


def unpack_frame(frame: dict, copy: int, cell_copy=None) -> dict:
    """One copy of a packed frame (``Simulation.snapshot()`` format), in local numbering.

    Parameters
    ----------
    frame : dict
        A frame of a packed simulation.
    copy : int
    cell_copy : (C,) array_like, optional
        Each cell's copy (default: the frame's ``cell_copy``).

    Returns
    -------
    dict
        The frame of the copy: its cells (ids ``0 … C_i − 1``), its junctions and vertices
        in the packed order (the lone run's order until the first T1 anywhere in the
        ensemble; compare later frames with :func:`canonical_frame`), its four-fold records;
        scalars (``t``, ``step``, ``phase``) unchanged; no ``cell_copy``.

    Raises
    ------
    ValueError
        Unknown copy; a junction or vertex shared between copies; a per-element key this
        function cannot attribute.
    """
    cc = _cell_copy_of(frame, cell_copy)
    c0, c1 = _cell_range(cc, copy)
    ec = np.asarray(frame["edge_cells"])
    ev = np.asarray(frame["edge_vertices"])
    owner = cc[ec.max(axis=1)]
    lo_owner = np.where(ec.min(axis=1) >= 0, cc[np.maximum(ec.min(axis=1), 0)], owner)
    if np.any(owner != lo_owner):
        e = int(np.flatnonzero(owner != lo_owner)[0])
        raise ValueError(f"junction {e} joins cells of copies {lo_owner[e]} and {owner[e]}")
    sel_e = np.flatnonzero(owner == copy)
    nv = len(frame["x"])
    vowner = np.full(nv, -1, np.int64)
    vowner[ev.ravel()] = np.repeat(owner, 2)
    check = np.full(nv, -1, np.int64)
    check[ev[::-1].ravel()] = np.repeat(owner[::-1], 2)
    if np.any(vowner != check):
        v = int(np.flatnonzero(vowner != check)[0])
        raise ValueError(f"vertex {v} is shared between copies {check[v]} and {vowner[v]}")
    sel_v = np.flatnonzero(vowner == copy)
    vmap = np.full(nv, -1, np.int64)
    vmap[sel_v] = np.arange(len(sel_v))
    off = np.asarray(frame["cell_offsets"])
    cv = np.asarray(frame["cell_vertices"])
    out = {}
    counts = {"V": nv, "E": len(ec), "C": len(cc)}
    ff = np.asarray(frame.get("ff_vertex", np.zeros(0, np.int32)))
    sel_ff = np.flatnonzero(vmap[ff] >= 0) if len(ff) else np.zeros(0, np.int64)
    for key, value in frame.items():
        if key == CELL_COPY_KEY:
            continue
        a = np.asarray(value)
        if a.ndim == 0:
            out[key] = value
        elif key == "edge_vertices":
            out[key] = vmap[a[sel_e]].astype(a.dtype)
        elif key == "edge_cells":
            out[key] = _local_cells(a[sel_e], c0)
        elif key == "cell_offsets":
            out[key] = (a[c0: c1 + 1] - a[c0]).astype(a.dtype)
        elif key == "cell_vertices":
            out[key] = vmap[cv[off[c0]: off[c1]]].astype(a.dtype)
        elif key == "ff_vertex":
            out[key] = vmap[a[sel_ff]].astype(a.dtype)
        elif key == "ff_cells":
            out[key] = _local_cells(a[sel_ff], c0)
        elif key.startswith("ff_"):
            out[key] = a[sel_ff]
        elif key in VERTEX_KEYS:
            out[key] = a[sel_v]
        elif key in EDGE_KEYS:
            out[key] = a[sel_e]
        elif key in CELL_KEYS:
            out[key] = a[c0:c1]
        else:
            kinds = [k for k, n in counts.items() if n == len(a)]
            if len(kinds) != 1:
                raise ValueError(f"frame key {key!r} (length {len(a)}) is neither known nor "
                                 "unambiguously per vertex, junction or cell")
            sel = {"V": sel_v, "E": sel_e, "C": np.arange(c0, c1)}[kinds[0]]
            out[key] = a[sel]
    return out


def _tissue_frame(tissue: Tissue) -> dict:
    offsets, verts = tissue.cell_csr()
    return {"x": tissue.x, "vertex_pull": tissue.vertex_pull, "cell_offsets": offsets,
            "cell_vertices": verts, "cell_type": tissue.cell_type,
            "edge_vertices": tissue.edge_vertices(), "edge_cells": tissue.edge_cells(),
            "l0": tissue.l0, "myosin": tissue.myosin.reshape(-1, 2)}


def unpack_tissue(tissue: Tissue, copy: int, cell_copy) -> Tissue:
    """One copy of a packed tissue as a tissue of its own (local numbering; see
    :func:`unpack_frame`), e.g. to validate it."""
    f = unpack_frame(_tissue_frame(tissue), copy, cell_copy)
    return Tissue.from_arrays(f["x"], f["edge_vertices"], f["edge_cells"], f["cell_offsets"],
                              f["cell_vertices"], f["cell_type"], f["vertex_pull"], f["l0"],
                              f["myosin"])


def check_packed(tissue: Tissue, cell_copy) -> None:
    """Validate a packed tissue: no junction or vertex shared between copies, and every copy a
    valid patch (:meth:`Tissue.validate`).

    Raises
    ------
    t1taichi.mesh.MeshError or ValueError
        Naming the copy and what is wrong.
    """
    from t1taichi.mesh import MeshError

    cc = np.asarray(cell_copy)
    if cc.shape != (tissue.n_cells,):
        raise ValueError(f"cell_copy has shape {cc.shape}, expected ({tissue.n_cells},)")
    total = 0
    for copy in range(int(cc.max()) + 1):
        try:
            sub = unpack_tissue(tissue, copy, cc)  # validates
        except MeshError as err:
            raise MeshError(f"copy {copy}: {err}") from None
        total += sub.n_vertices
    if total != tissue.n_vertices:
        raise ValueError(f"{tissue.n_vertices - total} vertices belong to no copy")


def split_events(events, copy: int, cell_copy) -> np.ndarray:
    """The events of one copy, with its local cell ids.

    Parameters
    ----------
    events : (n,) EVENT_DTYPE
        The packed simulation's log (``sim.events.array``).
    copy : int
    cell_copy : (C,) array_like

    Returns
    -------
    (m,) EVENT_DTYPE
        The copy's records in log order.  ``vertex`` is set to −1: vertex indices depend on
        how T1s in all copies renumbered the packed mesh and are not those of a lone run;
        every other field equals the lone run's.
    """
    ev = np.asarray(events)
    if ev.dtype != EVENT_DTYPE:
        raise ValueError(f"events have dtype {ev.dtype}, expected EVENT_DTYPE")
    cc = np.asarray(cell_copy)
    c0, _ = _cell_range(cc, copy)
    out = ev[cc[ev["cells"][:, 0]] == copy].copy()
    out["cells"] = _local_cells(out["cells"], c0)
    out["vertex"] = -1
    return out


def canonical_frame(frame: dict) -> dict:
    """The frame with vertices, junctions and four-fold records renumbered by topology alone.

    Cells are never renumbered and each cell's vertex list starts at a fixed half-edge, so a
    vertex is identified by (the smallest cell around it, its position in that cell's list);
    a junction by its two cells and its two vertices, oriented with the smaller cell (−1,
    the outside, first) on the left of its first half-edge.  Two runs that made the same
    topology changes give equal canonical frames even when swap-removals numbered their
    elements differently.

    Returns
    -------
    dict
        A new frame: ``x``, ``f_ext``, ``vertex_pull`` reordered; ``edge_*``, ``l0``,
        ``myosin`` (columns swapped with ``edge_cells``), ``tension`` reordered; indices
        remapped; ``ff_*`` sorted by vertex; cells and scalars unchanged.
    """
    off = np.asarray(frame["cell_offsets"])
    cv = np.asarray(frame["cell_vertices"]).astype(np.int64)
    nv = len(frame["x"])
    ns = np.diff(off)
    cell_of = np.repeat(np.arange(len(ns)), ns)
    pos = np.arange(len(cv)) - off[cell_of]
    width = int(ns.max()) + 1
    vkey = np.full(nv, np.iinfo(np.int64).max)
    np.minimum.at(vkey, cv, cell_of * width + pos)
    vorder = np.argsort(vkey, kind="stable")
    vmap = np.empty(nv, np.int64)
    vmap[vorder] = np.arange(nv)
    ec = np.asarray(frame["edge_cells"]).copy()
    ev = np.asarray(frame["edge_vertices"]).copy()
    my = np.asarray(frame["myosin"]).copy()
    flip = ec[:, 0] > ec[:, 1]
    for a in (ec, ev, my):
        a[flip] = a[flip][:, ::-1]
    eorder = np.lexsort((vkey[ev[:, 1]], vkey[ev[:, 0]], ec[:, 1], ec[:, 0]))
    out = dict(frame)
    for key in VERTEX_KEYS:
        if key in frame:
            out[key] = np.asarray(frame[key])[vorder]
    out["cell_vertices"] = vmap[cv].astype(np.asarray(frame["cell_vertices"]).dtype)
    out["edge_cells"] = ec[eorder]
    out["edge_vertices"] = vmap[ev[eorder]].astype(ev.dtype)
    out["myosin"] = my[eorder]
    for key in ("l0", "tension"):
        if key in frame:
            out[key] = np.asarray(frame[key])[eorder]
    if "ff_vertex" in frame and len(frame["ff_vertex"]):
        ff = np.asarray(frame["ff_vertex"])
        forder = np.argsort(vkey[ff], kind="stable")
        for key in frame:
            if key.startswith("ff_"):
                out[key] = np.asarray(frame[key])[forder]
        out["ff_vertex"] = vmap[ff[forder]].astype(ff.dtype)
    return out


def engine_inputs(cell_copy, seeds) -> dict:
    """The per-cell and per-copy arrays an ensemble-aware engine uploads (docs/SWEEPS.md).

    Parameters
    ----------
    cell_copy : (C,) array_like
        From :func:`pack`.
    seeds : sequence of int
        One noise seed per copy.

    Returns
    -------
    dict
        ``c_copy`` (C,) int32, ``copy_off`` (K,) int32 (the first cell of each copy),
        ``copy_seed`` (K,) int32: the device fields of the same names
        (:class:`t1taichi.engine.state.DeviceState`).  A lone run is ``c_copy = 0``,
        ``copy_off = [0]``, ``copy_seed = [seed]``.
    """
    cc = np.asarray(cell_copy, np.int32)
    k = int(cc.max()) + 1
    seeds = np.asarray(seeds, np.int64)
    if seeds.shape != (k,):
        raise ValueError(f"{len(seeds)} seeds for {k} copies")
    if np.any((seeds < 0) | (seeds > 2**31 - 1)):
        raise ValueError("seeds must lie in [0, 2^31 - 1]")
    cell0 = np.array([_cell_range(cc, i)[0] for i in range(k)], np.int32)
    return {"c_copy": cc, "copy_off": cell0, "copy_seed": seeds.astype(np.int32)}


def noise_keys(edge_cells, inputs: dict):
    """(seed, c_lo, c_hi) of every junction's noise key as the ensemble engine forms it.

    The copy of a junction is that of its cell with the larger index (a junction always has
    one; the other may be the outside, −1); its cells are shifted to local ids
    (``c − copy_off[copy]``, −1 kept) before ordering (``t1taichi.engine.rng.noise_pair``
    does the same on the device).  For copy i this is exactly the key
    ``(s_i, lo, hi)`` of the lone run, so :func:`t1taichi.engine.rng.normal_pair` gives it
    the same numbers at every step.

    Parameters
    ----------
    edge_cells : (E, 2) int
    inputs : dict
        From :func:`engine_inputs`.

    Returns
    -------
    seed, c_lo, c_hi : (E,) int64
    """
    ec = np.asarray(edge_cells, np.int64)
    copy = inputs["c_copy"][ec.max(axis=1)].astype(np.int64)
    base = inputs["copy_off"][copy].astype(np.int64)
    local = np.where(ec >= 0, ec - base[:, None], -1)
    return (inputs["copy_seed"][copy].astype(np.int64), local.min(axis=1),
            local.max(axis=1))


@dataclass(frozen=True)
class Ensemble:
    """K copies of a scene packed into one tissue (from :func:`pack_scene`).

    Attributes
    ----------
    tissue : Tissue
    cell_copy : (C,) int32
    offsets : Offsets
    seeds : tuple of int
    cell_params : dict or None
        Packed per-cell overrides for ``Simulation(cell_params=...)``.
    """

    tissue: Tissue
    cell_copy: np.ndarray
    offsets: Offsets
    seeds: tuple
    cell_params: dict | None = None

    @property
    def n_copies(self) -> int:
        """K."""
        return self.offsets.n_copies

    def unpack_frame(self, frame: dict, copy: int) -> dict:
        """:func:`unpack_frame` with this ensemble's cell copies."""
        return unpack_frame(frame, copy, self.cell_copy)

    def split_events(self, events, copy: int) -> np.ndarray:
        """:func:`split_events` with this ensemble's cell copies."""
        return split_events(events, copy, self.cell_copy)

    def engine_inputs(self) -> dict:
        """:func:`engine_inputs` of this ensemble."""
        return engine_inputs(self.cell_copy, self.seeds)

    def simulation(self, scene, observers=()):
        """The packed simulation of ``scene``'s parameters, protocol and options (its
        ``run.seed`` is replaced by the copies' seeds).

        Returns
        -------
        t1taichi.simulation.Simulation
            Each copy evolves as a lone ``scene.simulation()`` with its seed, bit for bit on
            the CPU; read it back with :meth:`unpack_frame`, :meth:`split_events` and
            :func:`copy_summaries`.
        """
        from t1taichi.simulation import Simulation

        return Simulation(self.tissue, scene.params, scene.protocol, scene.options,
                          cell_params=self.cell_params, observers=observers,
                          scene=dict(scene.info(), copies=len(self.seeds)),
                          copies=(self.cell_copy, np.asarray(self.seeds)))


def pack_scene(scene, seeds) -> Ensemble:
    """K copies of a scene's tissue (and per-cell parameters), one per seed."""
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("pack_scene() needs at least one seed")
    tissue, cc, offsets = pack([scene.tissue] * len(seeds))
    cp = pack_cell_params([scene.cell_params] * len(seeds), [scene.tissue.n_cells] * len(seeds))
    return Ensemble(tissue=tissue, cell_copy=cc, offsets=offsets, seeds=seeds, cell_params=cp)


class _CopyView:
    """What :func:`t1taichi.runs.run_summary` reads of a simulation, for one copy."""

    def __init__(self, sim, events, seed):
        from types import SimpleNamespace

        from t1taichi.events import EventLog

        self.events = EventLog(events)
        self.protocol, self.step, self.t = sim.protocol, sim.step, sim.t
        self.wall_time = sim.wall_time
        self.options = SimpleNamespace(seed=seed)
        self.tissue = None

    @staticmethod
    def central_pair(tissue=None):
        """The central pair of the lone scene's ``tissue`` (copies keep its local ids)."""
        from t1taichi.mesh import central_pair

        return None if tissue is None else central_pair(tissue)


def copy_summaries(sim, ensemble: Ensemble, scene) -> list[dict]:
    """:func:`t1taichi.runs.run_summary` of every copy of a packed simulation.

    ``scene`` is the lone scene (its tissue gives the copy's central junction in local ids);
    each summary has the copy's own seed and events; ``wall_time_s`` is the whole ensemble's.
    """
    from t1taichi.runs import run_summary

    ev = sim.events.array
    return [run_summary(_CopyView(sim, ensemble.split_events(ev, i), ensemble.seeds[i]), scene)
            for i in range(ensemble.n_copies)]


def layout_offsets(tissues, gap: float = 2.0) -> np.ndarray:
    """(K, 2) translations that place the copies side by side along x, ``gap`` apart (a),
    for drawing a packed frame; the simulation itself uses untranslated positions."""
    shifts, left = [], 0.0
    for t in tissues:
        lo, hi = t.x[:, 0].min(), t.x[:, 0].max()
        shifts.append((left - lo, 0.0))
        left += hi - lo + gap
    return np.asarray(shifts)
