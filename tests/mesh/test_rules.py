"""The short-junction rule (t1taichi.mesh.rules) and its primitives on constructed meshes.

Each case of the rule on a mesh that has it; the device's copy of the rule
(``physics.short_junction_action``) gives the same action for every junction of those meshes;
the primitives keep the mesh valid (``validate()``, Euler characteristic) in each case.
"""

import numpy as np
import pytest
import taichi as ti

from t1taichi import ModelParams, RunOptions, Simulation
from t1taichi.engine import physics
from t1taichi.engine.state import N_E
from t1taichi.mesh import Tissue, collapse_edge, hexagonal_patch, pairing_cells, split_vertex
from t1taichi.mesh.rules import COLLAPSE, RESOLVE, WAIT, short_junction_actions
from t1taichi.mesh.tissue import MeshError
from tests.arch import ARCH


@ti.kernel
def _device_actions(s: ti.template(), out: ti.types.ndarray()):
    for e in range(s.ctrl[N_E]):
        out[e] = physics.short_junction_action(s, e)


def _device(tissue) -> np.ndarray:
    sim = Simulation(tissue, ModelParams(noise=0.0), options=RunOptions(arch=ARCH))
    out = np.zeros(tissue.n_edges, np.int32)
    _device_actions(sim.state, out)
    sim.close()
    return out


def _hex():
    return hexagonal_patch(7, 7)


def _edges(t, boundary_edge, ends):
    """Junctions by kind: on the boundary or not, and their end vertices' (boundary, degree)
    pairs as a sorted tuple."""
    ev, eb = t.edge_vertices(), t.edge_boundary()
    deg, bnd = t.vertex_degree(), t.vertex_boundary()
    return [e for e in range(t.n_edges) if eb[e] == boundary_edge
            and sorted(zip(bnd[ev[e]].tolist(), deg[ev[e]].tolist(), strict=True)) == ends]


def _with_fourfold():
    """The 7 × 7 patch with one interior junction collapsed (a four-fold vertex)."""
    t = _hex()
    e = _edges(t, False, [(False, 3), (False, 3)])[10]
    collapse_edge(t, e)
    return t


def _two_squares():
    """Two unit squares side by side: their shared junction runs from boundary to boundary."""
    x = np.array([[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1]], float)
    return Tissue.from_polygons(x, [[0, 1, 4, 3], [1, 2, 5, 4]])


def _with_triangle():
    """A 7 × 7 patch in which a forward T1 made a cell a triangle... built directly: a
    triangle inside a ring of cells."""
    t = _hex()
    # shrink a hexagon to a triangle: collapse three of its sides (alternate ones)
    c = 24
    for _ in range(3):
        hs = t.cell_hedges_rows([c], 12)[0]
        hs = hs[hs >= 0]
        ok = [h >> 1 for h in hs if short_junction_actions(t, [h >> 1])[0] == COLLAPSE]
        e = ok[0]
        res = collapse_edge(t, e)
        k = [k for k in (0, 1) if c not in pairing_cells(t, res.vertex, k)[0]][0]
        arms = t.vertex_outgoing_rows([res.vertex])[0]
        d = t.x[t.he_origin[arms[(k + 0) % 4] ^ 1]] - t.x[t.he_origin[arms[(k + 2) % 4] ^ 1]]
        gain = pairing_cells(t, res.vertex, k)[0]
        split_vertex(t, res.vertex, k, d, 0.3, 0.3, {gain[0]: 0.5, gain[1]: 0.5})
    return t, c


CASES = {
    "interior, three-fold ends": (lambda: _hex(), False, [(False, 3), (False, 3)], COLLAPSE),
    "inside junction, one end on the boundary": (lambda: _hex(), False,
                                                 [(False, 3), (True, 3)], COLLAPSE),
    "boundary, three-fold ends": (lambda: _hex(), True, [(True, 3), (True, 3)], COLLAPSE),
    "boundary, a two-fold corner": (lambda: _hex(), True, [(True, 2), (True, 3)], COLLAPSE),
    "boundary, two corners": (lambda: _hex(), True, [(True, 2), (True, 2)], COLLAPSE),
    "a four-fold end": (_with_fourfold, False, [(False, 3), (False, 4)], RESOLVE),
    "inside junction, both ends on the boundary": (_two_squares, False,
                                                   [(True, 3), (True, 3)], WAIT),
}


@pytest.mark.parametrize("case", list(CASES))
def test_rule_case_on_a_mesh_that_has_it(case):
    make, on_boundary, ends, action = CASES[case]
    t = make()
    edges = _edges(t, on_boundary, ends)
    assert edges, f"the mesh has no junction of the case {case!r}"
    assert set(short_junction_actions(t, edges).tolist()) == {action}


def test_triangle_sides_wait():
    t, c = _with_triangle()
    t.validate()
    assert t.cell_nsides()[c] == 3
    sides = [int(h) >> 1 for h in t.cell_hedges_rows([c], 12)[0] if h >= 0]
    assert set(short_junction_actions(t, sides).tolist()) == {WAIT}
    with pytest.raises(MeshError, match="triangle"):
        collapse_edge(t, sides[0])


@pytest.mark.parametrize("make", [_hex, _with_fourfold, _two_squares,
                                  lambda: _with_triangle()[0]])
def test_device_rule_equals_host_rule(make):
    t = make()
    np.testing.assert_array_equal(_device(t), short_junction_actions(t))


def _boundary_collapse(ends):
    t = _hex()
    e = _edges(t, True, ends)[0]
    euler = t.euler_characteristic()
    inner = int(max(t.edge_cells()[e]))
    sides = int(t.cell_nsides()[inner])
    pulled = int(np.count_nonzero(t.vertex_pull))
    res = collapse_edge(t, e)
    t.validate()
    assert t.euler_characteristic() == euler
    assert t.cell_nsides()[inner] == sides - 1
    assert res.cells_lost[0] == -1 or res.cells_lost[1] == -1
    assert t.vertex_boundary()[res.vertex]
    return t, res, inner, pulled


def test_boundary_corner_merges():
    t, res, inner, _ = _boundary_collapse([(True, 2), (True, 3)])
    assert res.degree == 3 == t.vertex_degree()[res.vertex]


@pytest.mark.parametrize("pairing", ["backward", "forward"])
def test_boundary_collapse_then_split(pairing):
    """A boundary junction between three-fold vertices collapses into a four-fold vertex on
    the boundary; the backward split puts it back, the forward one moves the inner cell off
    the boundary (its two neighbours along the boundary become neighbours)."""
    t, res, inner, pulled = _boundary_collapse([(True, 3), (True, 3)])
    v = res.vertex
    assert res.degree == 4
    ks = {k: pairing_cells(t, v, k) for k in (0, 1)}
    k = [k for k, (gain, _) in ks.items()
         if (set(gain) == set(res.cells_lost)) == (pairing == "backward")][0]
    gain, other = ks[k]
    arms = t.vertex_outgoing_rows([v])[0]
    ua = sum(t.x[t.he_origin[arms[(k + j) % 4] ^ 1]] - t.x[v] for j in (0, 1))
    split = split_vertex(t, v, k, ua, 0.055, 0.055, {c: 0.5 for c in gain if c >= 0})
    t.validate()
    out_faces = t.he_face[np.flatnonzero(t.he_face < 0) ^ 1]
    assert (inner in out_faces) == (pairing == "backward")
    if pairing == "forward":
        assert set(gain) == set(t.edge_cells()[split.edge])
        assert -1 not in gain
    # the pull follows the boundary: no pulled vertex inside the patch
    bnd = t.vertex_boundary()
    assert np.all(t.vertex_pull[~bnd] == 0)
    assert np.count_nonzero(t.vertex_pull) >= pulled - 1


def test_inside_junction_with_a_boundary_end_moves_a_cell_onto_the_boundary():
    t = _hex()
    boundary_cells = set(t.he_face[np.flatnonzero(t.he_face < 0) ^ 1].tolist())
    ev = t.edge_vertices()
    # one whose far end has a cell away from the boundary
    e = [e for e in _edges(t, False, [(False, 3), (True, 3)])
         if set(t.he_face[np.isin(t.he_origin, ev[e])].tolist()) - boundary_cells - {-1}][0]
    lost = set(t.edge_cells()[e].tolist())
    res = collapse_edge(t, e)
    t.validate()
    assert res.degree == 4 and t.vertex_boundary()[res.vertex]
    k = [k for k in (0, 1) if set(pairing_cells(t, res.vertex, k)[0]) != lost][0]
    gain, other = pairing_cells(t, res.vertex, k)
    assert set(other) == lost
    assert -1 in gain  # the new junction is on the boundary: the fourth cell reaches it
    newcomer = [c for c in gain if c >= 0]
    assert len(newcomer) == 1 and newcomer[0] not in t.he_face[
        np.flatnonzero(t.he_face < 0) ^ 1]
    arms = t.vertex_outgoing_rows([res.vertex])[0]
    ua = sum(t.x[t.he_origin[arms[(k + j) % 4] ^ 1]] - t.x[res.vertex] for j in (0, 1))
    split_vertex(t, res.vertex, k, ua, 0.055, 0.055, {c: 0.5 for c in gain if c >= 0})
    t.validate()
    assert newcomer[0] in t.he_face[np.flatnonzero(t.he_face < 0) ^ 1]


def test_collapse_refuses_what_the_rule_refuses():
    t = _with_fourfold()
    e = _edges(t, False, [(False, 3), (False, 4)])[0]
    with pytest.raises(MeshError, match="four-fold"):
        collapse_edge(t, e)
    t = _two_squares()
    e = _edges(t, False, [(True, 3), (True, 3)])[0]
    with pytest.raises(MeshError, match="pinched"):
        collapse_edge(t, e)
