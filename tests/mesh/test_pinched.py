"""Pinched corners (t1taichi.mesh.rules.pinched_corners): a cell corner about to fold.

A corner narrower than ``ModelParams.min_corner`` makes its shorter side collapse onto that
side's far end.  Checked on a constructed mesh with one such corner: the host finds exactly it;
the device's copy (``physics.pinched_corner``) finds the same corner there and on a sheared
random patch with many acute corners; one step collapses the side onto its
far end, on the device path and the host path alike, leaving an unfolded mesh; the rule off
(``min_corner = 0``) leaves the corner alone.
"""

import numpy as np
import pytest
import taichi as ti

from t1taichi import ModelParams, RunOptions, Simulation
from t1taichi.engine import physics
from t1taichi.engine.state import N_C
from t1taichi.events import COLLAPSE
from t1taichi.mesh import hexagonal_patch, random_patch
from t1taichi.mesh.rules import FOLD_WINDOW, pinched_corners
from tests.arch import ARCH

#: The corner made by :func:`_pinched` (degrees) and the rule's threshold used here.
CORNER, THRESHOLD = 3.0, 5.0


@ti.kernel
def _device_pinch(s: ti.template(), pin: ti.types.ndarray(), far: ti.types.ndarray()):
    for c in range(s.ctrl[N_C]):
        physics.cell_geometry(s, c, 0)
        pin[c] = s.c_pinch[c]
        far[c] = s.c_pinch_far[c]


def _sim(tissue, min_corner, device_t1=True):
    """A noise-free simulation at a small dt (the swung arm leaves large forces)."""
    sim = Simulation(tissue, ModelParams(noise=0.0, min_corner=min_corner),
                     options=RunOptions(arch=ARCH, device_t1=device_t1))
    sim.set_phase(1, dt=0.001)
    return sim


def _device(tissue, min_corner):
    sim = Simulation(tissue, ModelParams(noise=0.0, min_corner=min_corner),
                     options=RunOptions(arch=ARCH))
    pin = np.zeros(tissue.n_cells, np.int64)
    far = np.zeros(tissue.n_cells, np.int64)
    _device_pinch(sim.state, pin, far)
    sim.close()
    return pin, far


def _pinched(corner=CORNER, check=True):
    """A 7 × 7 hexagonal patch in which one interior vertex's arm is swung (and shortened)
    to within ``corner`` degrees of the next arm counter-clockwise: the cell between them has
    a ``corner``° corner there (negative: the arm has swung past, the corner is inside out).
    Returns the tissue, that cell, the swung arm's half-edge and its far end."""
    t = hexagonal_patch(7, 7)
    bnd = t.vertex_boundary()
    dest = t.he_dest()
    rows = t.vertex_outgoing_rows(np.arange(t.n_vertices))
    v = next(v for v in range(t.n_vertices) if not bnd[v]
             and not bnd[dest[rows[v][rows[v] >= 0]]].any())
    arms = rows[v]
    h, g = int(arms[0]), int(arms[1])  # consecutive CCW: the cell between them is face(h)
    u = dest[h]
    db = t.x[dest[g]] - t.x[v]
    ang = np.arctan2(db[1], db[0]) - np.radians(corner)
    t.x[u] = t.x[v] + 0.6 * np.hypot(*db) * np.array([np.cos(ang), np.sin(ang)])
    if check:
        t.validate(unfolded=True)
    return t, int(t.he_face[h]), h, int(u)


def test_the_host_finds_the_one_pinched_corner():
    t, cell, h, u = _pinched()
    pin, far = pinched_corners(t, THRESHOLD)
    assert np.flatnonzero(pin >= 0).tolist() == [cell]
    assert (pin[cell], far[cell]) == (h, u)
    assert (pinched_corners(t, CORNER * 0.9)[0] < 0).all()
    assert (pinched_corners(t, 0.0)[0] < 0).all()


def test_a_corner_just_turned_inside_out_is_pinched_too():
    t, cell, h, u = _pinched(-CORNER, check=False)
    assert v_folded(t)
    pin, far = pinched_corners(t, THRESHOLD)
    assert (pin[cell], far[cell]) == (h, u)
    # further past than the window: not a corner that has just folded
    t2, cell2, _, _ = _pinched(-(FOLD_WINDOW + 5.0), check=False)
    assert pinched_corners(t2, THRESHOLD)[0][cell2] < 0
    np.testing.assert_array_equal(_device(t, THRESHOLD)[0], pin)


def v_folded(t):
    return len(t.folded_vertices()) > 0


@pytest.mark.parametrize("device_t1", [True, False], ids=["device", "host"])
def test_a_folded_corner_is_undone(device_t1):
    t, cell, h, u = _pinched(-CORNER, check=False)
    sim = _sim(t, THRESHOLD, device_t1)
    sim.run(steps=1)
    assert sim.events.array["kind"].tolist() == [COLLAPSE]
    sim.snapshot()
    sim.tissue.validate(unfolded=True)
    sim.close()


@pytest.mark.parametrize("mesh", ["pinched", "sheared random, 20°"])
def test_device_pinch_equals_host_pinch(mesh):
    if mesh == "pinched":
        t, threshold = _pinched()[0], THRESHOLD
    else:  # a shear x += 3y turns many corners acute (21 cells have one under 20°)
        t, threshold = random_patch(60, seed=3), 20.0
        t.x[:, 0] += 3.0 * t.x[:, 1]
    host = pinched_corners(t, threshold)
    assert (host[0] >= 0).sum() >= (1 if mesh == "pinched" else 10)
    dev = _device(t, threshold)
    np.testing.assert_array_equal(dev[0], host[0])
    np.testing.assert_array_equal(dev[1], host[1])


@pytest.mark.parametrize("device_t1", [True, False], ids=["device", "host"])
def test_a_pinched_corner_collapses_onto_the_far_end(device_t1):
    t, cell, h, u = _pinched()
    x_far = t.x[u].copy()
    x_mid = 0.5 * (t.x[u] + t.x[t.he_origin[h]])
    sim = _sim(t, THRESHOLD, device_t1)
    sim.run(steps=1)
    ev = sim.events.array
    assert ev["kind"].tolist() == [COLLAPSE]
    assert set(ev["cells"][0][:2].tolist()) == set(t.edge_cells()[h >> 1].tolist())
    snap = sim.snapshot()
    assert sim.tissue.n_vertices == t.n_vertices - 1
    merged = int(ev["vertex"][0]) if device_t1 else int(np.argmin(
        np.hypot(*(snap["x"] - x_far).T)))
    # it moved one step from the far end (dt |F| / ζ ≪ the distance to the midpoint)
    moved = np.hypot(*(sim.tissue.x[merged] - x_far))
    assert moved < 0.1 * np.hypot(*(x_mid - x_far))
    assert sim.tissue.vertex_degree()[merged] == 4
    sim.tissue.validate(unfolded=True)
    assert (pinched_corners(sim.tissue, THRESHOLD)[0] < 0).all()
    sim.close()


def test_device_and_host_paths_agree_on_a_pinched_corner():
    out = {}
    for device_t1 in (True, False):
        t = _pinched()[0]
        sim = _sim(t, THRESHOLD, device_t1)
        sim.run(steps=50)
        x = sim.snapshot()["x"]  # the two paths number the merged vertex differently
        out[device_t1] = (x[np.lexsort(x.T[::-1])], sim.events.array["kind"].tolist())
        sim.close()
    assert out[True][1] == out[False][1]
    np.testing.assert_allclose(out[True][0], out[False][0], atol=1e-12)


def test_the_rule_off_leaves_the_corner():
    t, cell, h, u = _pinched()
    sim = _sim(t, 0.0)
    sim.run(steps=1)
    assert len(sim.events) == 0
    sim.close()
