"""The half-edge mesh: construction, invariants, round trips, builders."""

import math

import numpy as np
import pytest

from t1taichi.config import CellType
from t1taichi.mesh import (
    MeshError,
    Tissue,
    central_pair,
    collapse_edge,
    hex_special_junctions,
    hexagonal_patch,
    random_patch,
    read_ajm_json,
    write_ajm_json,
)
from tests.shared_data import need


def _square_grid(n=3):
    x = np.array([[i, j] for j in range(n + 1) for i in range(n + 1)], float)
    cells = [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1,
              (j + 1) * (n + 1) + i] for j in range(n) for i in range(n)]
    return x, cells


def test_from_polygons_counts_and_invariants():
    x, cells = _square_grid(3)
    t = Tissue.from_polygons(x, cells)
    assert (t.n_vertices, t.n_edges, t.n_cells) == (16, 24, 9)
    assert t.euler_characteristic() == 1
    assert np.allclose(t.cell_areas(), 1.0) and np.allclose(t.cell_perimeters(), 4.0)
    assert np.allclose(t.cell_centroids()[4], [1.5, 1.5])
    out = t.vertex_outgoing()
    # CCW order: angles of the outgoing half-edges increase (mod 2π) along each row
    for v in range(t.n_vertices):
        hs = out[v][out[v] >= 0]
        d = t.x[t.he_dest()[hs]] - t.x[v]
        ang = np.arctan2(d[:, 1], d[:, 0])
        steps = np.diff(np.append(ang, ang[0])) % (2 * np.pi)
        assert np.all(steps > 0) and steps.sum() == pytest.approx(2 * np.pi)


@pytest.mark.parametrize("mutate, words", [
    (lambda x, c: (x, [c[0][::-1]] + c[1:]), "same direction"),
    (lambda x, c: (x, [[0, 1, 5, 1]] + c[1:]), "twice"),
    (lambda x, c: (np.vstack([x, [9, 9]]), c), "dangling"),
    (lambda x, c: (x, c + [[0, 1, 5, 4]]), "shared by 3 cells"),
    (lambda x, c: (x, [[0, 1]] + c[1:]), "at least 3"),
    (lambda x, c: (x, [[0, 1, 99, 4]] + c[1:]), "refers to vertex 99"),
])
def test_bad_meshes_are_rejected_with_named_element(mutate, words):
    x, cells = _square_grid(3)
    x, cells = mutate(x, cells)
    with pytest.raises(MeshError, match=words):
        Tissue.from_polygons(x, cells)


def test_clockwise_single_cell_and_pinched_patch_are_rejected():
    with pytest.raises(MeshError, match="area"):
        Tissue.from_polygons([[0, 0], [0, 1], [1, 1], [1, 0]], [[0, 1, 2, 3]])
    # two squares touching at one corner: the boundary passes the vertex twice
    x = [[0, 0], [1, 0], [1, 1], [0, 1], [2, 1], [2, 2], [1, 2]]
    with pytest.raises(MeshError, match="vertex 2"):
        Tissue.from_polygons(x, [[0, 1, 2, 3], [2, 4, 5, 6]])


def test_validate_catches_corruption():
    t = hexagonal_patch(7, 7)
    bad = t.copy()
    bad.he_next[[0, 1]] = bad.he_next[[1, 0]]
    with pytest.raises(MeshError):
        bad.validate()
    bad = t.copy()
    bad.x[bad.he_origin[bad.cell_he[3]]] += [0.0, 5.0]  # fold a cell over
    with pytest.raises(MeshError, match="cell"):
        bad.validate()
    bad = t.copy()
    bad.myosin[np.flatnonzero(bad.he_face < 0)[0]] = 1.0
    with pytest.raises(MeshError, match="outside"):
        bad.validate()


def test_from_arrays_round_trip_is_exact():
    t = hexagonal_patch(7, 7)
    e, _ = hex_special_junctions(t)
    collapse_edge(t, e)
    t.myosin[t.he_face >= 0] = np.linspace(0.1, 1.0, np.count_nonzero(t.he_face >= 0))
    off, cv = t.cell_csr()
    r = Tissue.from_arrays(t.x, t.edge_vertices(), t.edge_cells(), off, cv, t.cell_type,
                           t.vertex_pull, t.l0, t.myosin.reshape(-1, 2))
    for name in ("x", "he_origin", "he_face", "he_next", "cell_he", "l0", "myosin",
                 "cell_type", "vertex_pull"):
        assert np.array_equal(getattr(r, name), getattr(t, name)), name
    assert np.array_equal(r.vertex_outgoing(), t.vertex_outgoing())


def test_hexagonal_patch_matches_the_authors_input():
    ref = read_ajm_json(need("ajm_honeycomb_14LR.json"))
    t = hexagonal_patch()
    assert (t.n_cells, t.n_vertices, t.n_edges) == (ref.n_cells, ref.n_vertices, ref.n_edges)

    def cells(tt):
        off, cv = tt.cell_csr()
        return {frozenset(map(tuple, np.round(tt.x[cv[off[c]:off[c + 1]]], 9))):
                int(tt.cell_type[c]) for c in range(tt.n_cells)}

    assert cells(t) == cells(ref)  # same polygons (1e-9 a) with the same types
    for side in (-1, 1):
        a = set(map(tuple, np.round(t.x[t.vertex_pull == side], 9)))
        b = set(map(tuple, np.round(ref.x[ref.vertex_pull == side], 9)))
        assert a == b and len(a) == 21
    assert np.bincount(t.cell_type).tolist() == [144, 10, 4]
    c0, c1 = central_pair(t)
    e, shoulders = hex_special_junctions(t)
    ev = t.edge_vertices()[e]
    assert np.allclose(sorted(t.x[ev][:, 0]), [1.0, 2.0]) and np.allclose(t.x[ev][:, 1], 0)
    assert len(shoulders) == 4


def test_random_json_and_writer_round_trip(tmp_path):
    t, extras = read_ajm_json(need("ajm_random_40x40.json"), return_extras=True)
    assert t.n_cells == 615 and np.bincount(t.cell_type).tolist() == [95, 0, 520]
    assert extras["A0"].shape == (615,)
    h = hexagonal_patch(7, 7)
    write_ajm_json(h, tmp_path / "h.json")
    back = read_ajm_json(tmp_path / "h.json")
    assert np.allclose(np.sort(back.cell_areas()), np.sort(h.cell_areas()))
    assert np.array_equal(np.bincount(back.cell_type), np.bincount(h.cell_type))
    (tmp_path / "bad.json").write_text('{"mesh": {"vertices": [{"id": 0}], "faces": []}}')
    with pytest.raises(MeshError, match="bad.json: vertex record 0 has no 'r'"):
        read_ajm_json(tmp_path / "bad.json")


def test_random_patch_is_a_converged_cvt():
    t = random_patch(60, seed=4)
    t.validate()
    A0 = 1.5 * math.sqrt(3)
    assert t.cell_areas().mean() == pytest.approx(A0, rel=1e-9)  # the box is L² = N A0
    assert t.lloyd_iterations < 20_000
    assert set(np.unique(t.vertex_degree())) <= {2, 3}
    assert np.any(t.cell_type == CellType.ACTIVE) and np.any(t.cell_type == CellType.PASSIVE)
    again = random_patch(60, seed=4)
    assert np.array_equal(again.x, t.x)
