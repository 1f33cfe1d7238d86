"""Where a collapse merges its ends (t1taichi.mesh.rules.merge_vertex, engine.merge).

A collapse merges the two corners each of its cells has at the junction's ends.  On a
constructed mesh one cell has a 15° corner at one end of a junction shorter than l_T1, and its
side beyond that corner is short too (1.1 × the junction, just over l_T1): the two corners add
up to less than 180° and the side ends before the two sides' lines meet, so a merge at the
midpoint folds the mesh (checked: it does).  The rule moves the merge to
the end that folds nothing — either end, depending on which side of the junction the narrow
corner is — or, when both cells have such a corner (every place folds), leaves it at the
midpoint.
The kernels' copy of the midpoint test gives the host's answer for every junction (the host's
T1 pass takes the collapses that fail it); one step on the device path and on the host path
leaves the mesh unfolded, and with the rule off (``min_corner = 0``) the
device's collapse (tested one step later) leaves it folded.
"""

import copy

import numpy as np
import pytest
import taichi as ti

from t1taichi import ModelParams, RunOptions, Simulation
from t1taichi.engine import merge
from t1taichi.engine.state import N_E
from t1taichi.events import COLLAPSE
from t1taichi.mesh import collapse_edge, hexagonal_patch
from t1taichi.mesh.rules import FOLDS, MIDPOINT, merge_position, merge_vertex, winds_once
from tests.arch import ARCH

L_T1 = ModelParams().l_T1


def _rotate(v, degrees):
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _narrow(side=0, both=False, corner=15.0):
    """A 7 × 7 hexagonal patch with an interior junction e of 0.95 l_T1 whose cell on the
    left of half-edge 2e + side has a ``corner``° corner at that half-edge's origin, the side
    before it 1.1 × the junction (longer than l_T1: e is the only junction due); both: the
    other cell likewise at the other end.  Returns the tissue and e."""
    t = hexagonal_patch(7, 7)
    bnd, prev, org = t.vertex_boundary(), t.he_prev(), t.he_origin
    rows = t.vertex_outgoing_rows(np.arange(t.n_vertices))

    def away_from_the_boundary(e):
        arms = rows[org[[2 * e, 2 * e + 1]]].ravel()
        return not bnd[org[arms[arms >= 0] ^ 1]].any()

    e = next(e for e in range(t.n_edges) if away_from_the_boundary(e))
    h = 2 * e + side
    a, b = org[h], org[h ^ 1]
    length = 0.95 * L_T1
    u = (t.x[b] - t.x[a]) / np.hypot(*(t.x[b] - t.x[a]))
    t.x[b] = t.x[a] + length * u
    t.x[org[prev[h]]] = t.x[a] + 1.1 * length * _rotate(u, corner)
    if both:
        t.x[org[prev[h ^ 1]]] = t.x[b] + 1.1 * length * _rotate(-u, corner)
    t.validate(unfolded=True)
    return t, e


def _collapsed(t, e, where):
    t = copy.deepcopy(t)
    x = merge_position(t, e, where)
    merged = collapse_edge(t, e).vertex  # (it replaces t.x)
    t.x[merged] = x
    return t


@pytest.mark.parametrize("side", [0, 1])
def test_a_merge_that_would_fold_at_the_midpoint_goes_to_the_end_that_folds_nothing(side):
    t, e = _narrow(side)
    assert len(_collapsed(t, e, MIDPOINT).folded_vertices()) == 1
    where = merge_vertex(t, e)
    # the narrow corner's end goes: the merged vertex sits at the junction's other end
    assert where == t.he_origin[2 * e + 1 - side]
    _collapsed(t, e, where).validate(unfolded=True)
    assert merge_vertex(t, e, unfold=False) == MIDPOINT


def test_where_every_place_folds_the_collapse_waits():
    t, e = _narrow(both=True)
    for where in (MIDPOINT, *t.edge_vertices()[e]):
        assert len(_collapsed(t, e, int(where)).folded_vertices()) > 0
    assert merge_vertex(t, e) == FOLDS


@ti.kernel
def _device_winds_once(s: ti.template(), out: ti.types.ndarray()):
    for e in range(s.ctrl[N_E]):
        out[e] = merge.winds_once(s, e, -1)


@pytest.mark.parametrize("case", [(0, False), (1, False), (0, True)],
                         ids=["keep the second end", "keep the first end", "every place folds"])
def test_the_device_tests_the_midpoint_as_the_host(case):
    t, e = _narrow(*case)
    sim = Simulation(copy.deepcopy(t), ModelParams(noise=0.0), options=RunOptions(arch=ARCH))
    out = np.zeros(t.n_edges, np.int64)
    _device_winds_once(sim.state, out)
    sim.close()
    inner = np.flatnonzero((t.edge_cells() >= 0).all(axis=1)
                           & ~t.vertex_boundary()[t.edge_vertices()].any(axis=1))
    host = [winds_once(t, int(k), merge_position(t, int(k), MIDPOINT)) for k in inner]
    np.testing.assert_array_equal(out[inner], host)
    assert out[e] == 0 and out[inner].sum() == len(inner) - 1


def _one_step(t, min_corner, device_t1):
    """One step so short (dt = 1e-8) that the vertices do not move: the topology as made."""
    sim = Simulation(copy.deepcopy(t), ModelParams(noise=0.0, min_corner=min_corner),
                     options=RunOptions(arch=ARCH, device_t1=device_t1))
    sim.set_phase(1, dt=1e-8)
    sim.run(steps=1)
    sim.snapshot()
    return sim


@pytest.mark.parametrize("device_t1", [True, False], ids=["device", "host"])
@pytest.mark.parametrize("side", [0, 1])
def test_one_step_leaves_the_mesh_unfolded_and_without_the_rule_folded(side, device_t1):
    t, e = _narrow(side)
    sim = _one_step(t, 5.0, device_t1)
    assert sim.events.array["kind"][0] == COLLAPSE
    sim.tissue.validate(unfolded=True)
    sim.close()
    if device_t1:  # the device tests a collapse one step later: here it is as made
        sim = _one_step(t, 0.0, device_t1)
        assert sim.events.array["kind"].tolist() == [COLLAPSE]
        assert len(sim.tissue.folded_vertices()) > 0
        sim.close()


@pytest.mark.parametrize("device_t1", [True, False], ids=["device", "host"])
def test_a_collapse_that_folds_everywhere_takes_the_midpoint(device_t1):
    t, e = _narrow(both=True)
    sim = _one_step(t, 5.0, device_t1)
    ev = sim.events.array
    assert ev["kind"][0] == COLLAPSE  # it does not wait
    assert set(ev["cells"][0][:2].tolist()) == set(t.edge_cells()[e].tolist())
    sim.close()
