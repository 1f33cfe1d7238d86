"""Renumbering a mesh for memory locality (t1taichi.mesh.layout)."""

import numpy as np
import pytest

from t1taichi.mesh import MeshError, Renumbering, hexagonal_patch, random_patch
from t1taichi.mesh.layout import hilbert_index, renumber, spatial_order


def test_hilbert_index_visits_every_square_once_by_unit_steps():
    # the defining property of the Hilbert curve: consecutive indices are edge neighbours
    k = 5
    side = 2 ** k
    ij = np.stack(np.meshgrid(np.arange(side), np.arange(side), indexing="ij"), -1)
    pts = ij.reshape(-1, 2) + 0.5
    d = hilbert_index(pts, bits=k)
    assert np.array_equal(np.sort(d), np.arange(side * side))
    path = ij.reshape(-1, 2)[np.argsort(d)]
    assert np.all(np.abs(np.diff(path, axis=0)).sum(axis=1) == 1)


def test_hilbert_index_rejects_bad_input():
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        hilbert_index(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="bits"):
        hilbert_index(np.zeros((3, 2)), bits=40)


def _scrambled(t, seed=0):
    rng = np.random.default_rng(seed)
    order = Renumbering(rng.permutation(t.n_cells), rng.permutation(t.n_vertices),
                        rng.permutation(t.n_edges))
    return renumber(t, order), order


def test_renumber_keeps_the_mesh_and_maps_every_quantity():
    t = random_patch(80, seed=3)
    t.myosin[:] = np.where(t.he_face >= 0, np.random.default_rng(1).random(len(t.myosin)), 0)
    s, order = _scrambled(t)
    s.validate()
    assert s.euler_characteristic() == t.euler_characteristic()
    assert np.allclose(s.cell_areas(), t.cell_areas()[order.cells], rtol=0, atol=1e-12)
    assert np.allclose(s.cell_perimeters(), t.cell_perimeters()[order.cells], rtol=0,
                       atol=1e-12)
    assert np.array_equal(s.cell_nsides(), t.cell_nsides()[order.cells])
    assert np.array_equal(s.edge_lengths(), t.edge_lengths()[order.junctions])
    assert np.array_equal(s.myosin, t.myosin[order.half_edges()])
    assert np.array_equal(s.vertex_pull, t.vertex_pull[order.vertices])
    # the junction between two cells joins the same two cells, renamed
    old_pairs = {tuple(sorted(p)) for p in t.edge_cells()[order.junctions].tolist()}
    new_pairs = {tuple(sorted(order.cells[c] if c >= 0 else -1 for c in p))
                 for p in s.edge_cells().tolist()}
    assert new_pairs == old_pairs


def test_renumber_back_gives_the_same_arrays():
    t = random_patch(60, seed=2)
    s, order = _scrambled(t, seed=5)
    back = Renumbering(*(np.argsort(p) for p in order))
    r = renumber(s, back)
    for name in ("x", "he_origin", "he_face", "he_next", "cell_he", "cell_type",
                 "vertex_pull", "l0", "myosin"):
        assert np.array_equal(getattr(r, name), getattr(t, name)), name


def test_renumber_refuses_a_numbering_that_is_not_a_permutation():
    t = hexagonal_patch(5, 5)
    n = (t.n_cells, t.n_vertices, t.n_edges)
    cells = np.arange(n[0])
    cells[1] = 0
    with pytest.raises(MeshError, match="cells must be a permutation"):
        renumber(t, Renumbering(cells, np.arange(n[1]), np.arange(n[2])))
    with pytest.raises(MeshError, match="junctions must be a permutation"):
        renumber(t, Renumbering(np.arange(n[0]), np.arange(n[1]), np.arange(n[2] - 1)))


def _spread(t):
    """Mean index distance between the two vertices of a junction and its two cells."""
    ev = t.edge_vertices()
    ec = t.edge_cells()
    inner = (ec >= 0).all(axis=1)
    return (np.abs(ev[:, 0] - ev[:, 1]).mean(),
            np.abs(ec[inner, 0] - ec[inner, 1]).mean())


def test_spatial_order_puts_neighbours_close_in_memory():
    t = random_patch(2000, seed=0, tol=1e-3)
    s, order = spatial_order(t)
    s.validate()
    v0, c0 = _spread(t)
    v1, c1 = _spread(s)
    # the generator's numbering: hundreds of elements apart; spatial: a few tens
    assert v0 > 400 and c0 > 300
    assert v1 < 0.1 * v0 and c1 < 0.1 * c0
    assert np.allclose(s.cell_areas(), t.cell_areas()[order.cells], rtol=0, atol=1e-12)
    # deterministic
    s2, order2 = spatial_order(t)
    assert all(np.array_equal(a, b) for a, b in zip(order, order2, strict=True))
