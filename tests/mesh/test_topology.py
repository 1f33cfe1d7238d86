"""The topology primitives: refused collapses leave the tissue as it was; collapse then split."""

import numpy as np
import pytest

from t1taichi.mesh import (
    MeshError,
    Tissue,
    central_pair,
    collapse_edge,
    hex_special_junctions,
    hexagonal_patch,
    pairing_cells,
    split_vertex,
)


def test_collapse_refusals_leave_the_tissue_unchanged():
    t = hexagonal_patch(7, 7)
    snap = t.copy()
    e, shoulders = hex_special_junctions(t)
    pair = set(central_pair(t))
    collapse_edge(t, e)
    # a shoulder now ends at the four-fold vertex: refused (no degree > 4)
    ec = t.edge_cells()
    touching = [j for j in range(t.n_edges) if pair & set(ec[j]) and
                4 in t.vertex_degree()[t.edge_vertices()[j]]]
    before = t.copy()
    with pytest.raises(MeshError, match="degree"):
        collapse_edge(t, touching[0])
    for name in ("x", "he_origin", "he_next", "l0"):
        assert np.array_equal(getattr(t, name), getattr(before, name))
    assert snap.n_edges == t.n_edges + 1


def test_triangle_refusal():
    # a triangle inside a triangle of three quads: its junctions end at three-fold interior
    # vertices, so only the triangle rule refuses them
    x = [[0, 0], [4, 0], [2, 3.46], [1.5, 0.8], [2.5, 0.8], [2, 1.7]]
    t = Tissue.from_polygons(x, [[3, 4, 5], [0, 1, 4, 3], [1, 2, 5, 4], [2, 0, 3, 5]])
    e = int(np.flatnonzero((np.sort(t.edge_vertices(), axis=1) == [3, 4]).all(axis=1))[0])
    with pytest.raises(MeshError, match="triangle"):
        collapse_edge(t, e)


def test_collapse_then_split_both_ways():
    t = hexagonal_patch(7, 7)
    e, _ = hex_special_junctions(t)
    pair = set(central_pair(t))
    ns0 = t.cell_nsides()
    res = collapse_edge(t, e)
    t.validate()
    assert set(res.cells_lost) == pair
    v = res.vertex
    ks = {frozenset(pairing_cells(t, v, k)[0]): k for k in (0, 1)}
    back = ks[frozenset(pair)]
    fwd = 1 - back
    gain, _ = pairing_cells(t, v, fwd)
    # forward: a real T1
    t1 = t.copy()
    sres = split_vertex(t1, v, fwd, [0, 1], 0.022, 0.022, {gain[0]: 0.5, gain[1]: 0.5})
    t1.validate()
    ns = t1.cell_nsides()
    assert all(ns[c] == ns0[c] - 1 for c in pair)
    assert all(ns[c] == ns0[c] + 1 for c in gain)
    assert t1.edge_lengths()[sres.edge] == pytest.approx(0.022)
    # backward: the original neighbours again
    t2 = t.copy()
    split_vertex(t2, v, back, [1, 0], 0.022, 0.7, {c: 0.3 for c in pair})
    t2.validate()
    assert np.array_equal(t2.cell_nsides(), ns0)
    with pytest.raises(MeshError, match="four-fold|degree"):
        split_vertex(t1, sres.vertex_a, 0, [1, 0], 0.022, 0.022, {})


def test_append_grows_in_place_and_leaves_other_arrays_alone():
    from t1taichi.mesh.topology import _append

    a = np.arange(5, dtype=np.int32)
    b = _append(a, [7, 8])
    assert b.tolist() == [0, 1, 2, 3, 4, 7, 8] and a.tolist() == [0, 1, 2, 3, 4]
    c = _append(b[:6], [9])  # a shrunk view: written into its buffer's spare rows
    assert c.tolist() == [0, 1, 2, 3, 4, 7, 9] and np.shares_memory(b, c)
    x = np.zeros((3, 2))
    y = _append(x, [1.0, 2.0])
    assert y.shape == (4, 2) and y[3].tolist() == [1.0, 2.0] and x.shape == (3, 2)
    strided = np.arange(10)[::2]
    assert _append(strided, [99]).tolist() == [0, 2, 4, 6, 8, 99]


def test_local_queries_match_the_whole_mesh_through_many_changes():
    """Collapses and splits keep the vertex -> half-edge index exact (so no query needs a
    pass over the mesh), and the local arms walk gives the rows of the whole-mesh gather,
    on a random patch through 40 collapses (boundary ones too) and the splits of their
    four-fold vertices."""
    from t1taichi.mesh import collapse_action, random_patch
    from t1taichi.mesh.rules import COLLAPSE

    t = random_patch(120, seed=7)
    t.vertex_half_edges([0])  # build the index once
    rng = np.random.default_rng(3)
    fourfold = []
    for step in range(40):
        allowed = [e for e in rng.permutation(t.n_edges)[:60]
                   if collapse_action(t, e) == COLLAPSE]
        res = collapse_edge(t, int(allowed[0]))
        fourfold = [res.moved_vertex.get(v, v) for v in fourfold]
        if res.degree == 4:
            fourfold.append(res.vertex)
        if step % 3 == 2 and fourfold:  # split the oldest four-fold vertex forward
            v = fourfold.pop(0)
            gain, _ = pairing_cells(t, v, 0)
            split_vertex(t, v, 0, [1.0, 0.3], 0.02, 0.02, {c: 0.5 for c in gain})
        t.validate()
        assert t.vertex_index_builds == 1, step  # never stale, never rebuilt
        assert np.array_equal(t.vertex_outgoing_rows(np.arange(t.n_vertices)),
                              t.vertex_outgoing()), step


def test_a_stale_vertex_index_is_found_and_rebuilt():
    t = hexagonal_patch(5, 5)
    h = t.vertex_half_edges(np.arange(t.n_vertices))
    assert np.array_equal(t.he_origin[h], np.arange(t.n_vertices))
    t._vertex_he[:] = 0  # every entry wrong: each names half-edge 0
    h = t.vertex_half_edges(np.arange(t.n_vertices))
    assert np.array_equal(t.he_origin[h], np.arange(t.n_vertices))
    assert t.vertex_index_builds == 2
    assert np.array_equal(t.vertex_outgoing_rows(np.arange(t.n_vertices)), t.vertex_outgoing())
