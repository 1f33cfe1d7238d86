"""Pinched corners (t1taichi.mesh.rules.pinched_corners): a cell corner about to fold.

A corner narrower than ``ModelParams.min_corner`` makes its shorter side collapse onto that
side's far end.  Checked on a constructed mesh with one such corner: the host finds exactly it;
the device's copy (``physics.pinched_corner``) finds the same corner there and on a sheared
random patch with many acute corners; one step collapses the side onto its
far end, on the device path and the host path alike, leaving an unfolded mesh; the rule off
(``min_corner = 0``) leaves the corner alone.  The same for a corner of the patch's outline
(``pinched_outline``, ``physics.outline_far``): a crack in the boundary closing.
"""

import numpy as np
import pytest
import taichi as ti

from t1taichi import ModelParams, RunOptions, Simulation
from t1taichi.engine import physics
from t1taichi.engine.state import N_C, N_E
from t1taichi.events import COLLAPSE
from t1taichi.mesh import hexagonal_patch, random_patch
from t1taichi.mesh.rules import FOLD_WINDOW, pinched_corners, pinched_outline, vertex_folded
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


def _hexagons_inner_vertex():
    """A 7 × 7 hexagonal patch, a vertex whose neighbours are all interior, its outgoing
    half-edges (counter-clockwise, −1 padded) and the patch's half-edge destinations."""
    t = hexagonal_patch(7, 7)
    bnd = t.vertex_boundary()
    dest = t.he_dest()
    rows = t.vertex_outgoing_rows(np.arange(t.n_vertices))
    v = next(v for v in range(t.n_vertices) if not bnd[v]
             and not bnd[dest[rows[v][rows[v] >= 0]]].any())
    return t, v, rows[v], dest


def _pinched(corner=CORNER, check=True):
    """A 7 × 7 hexagonal patch in which one interior vertex's arm is swung (and shortened)
    to within ``corner`` degrees of the next arm counter-clockwise: the cell between them has
    a ``corner``° corner there (negative: the arm has swung past, the corner is inside out).
    Returns the tissue, that cell, the swung arm's half-edge and its far end."""
    t, v, arms, dest = _hexagons_inner_vertex()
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
    np.testing.assert_array_equal(_device(t, THRESHOLD)[0], pin)


def test_a_corner_further_inside_out_is_pinched_where_its_vertex_is_folded():
    """Past the fold window a corner counts only at a folded vertex (arms winding twice, as a
    collapse whose every merge place folds leaves one): the swung arm 35° past its neighbour
    folds the vertex and is pinched; a cell's deep concave corner (≈ 310°) at a vertex that
    winds once is not.  Host and device alike."""
    t, cell, h, u = _pinched(-(FOLD_WINDOW + 5.0), check=False)
    v = int(t.he_origin[h])
    assert vertex_folded(t, v) and v_folded(t)
    pin, far = pinched_corners(t, THRESHOLD)
    assert pin[cell] == h and far[cell] in (u, v)  # the swung arm (its far end's corner
    dev = _device(t, THRESHOLD)                    # may be the narrower one)
    np.testing.assert_array_equal(dev[0], pin)
    np.testing.assert_array_equal(dev[1], far)
    t2, cell2, corner = _concave()
    assert 270.0 < corner < 360.0 - FOLD_WINDOW
    pin2, _ = pinched_corners(t2, THRESHOLD)
    assert pin2[cell2] < 0
    np.testing.assert_array_equal(_device(t2, THRESHOLD)[0], pin2)


def _concave():
    """A 7 × 7 hexagonal patch with one interior vertex pushed through the centre of one of
    its cells and beyond: that cell keeps a simple outline with a deep concave corner
    (306°) at a vertex whose arms still wind once.  Returns the tissue, the cell and the
    corner (°)."""
    t, v, arms, _ = _hexagons_inner_vertex()
    h = int(arms[0])
    cell = int(t.he_face[h])
    hs = t.cell_hedges_rows(np.array([cell]), int(t.cell_nsides().max()))[0]
    ring = t.he_origin[hs[hs >= 0]]  # counter-clockwise
    centre = t.x[ring].mean(axis=0)
    t.x[v] = centre + 1.2 * (centre - t.x[v])
    t.validate(unfolded=True)
    i = list(ring).index(v)
    d_prev, d_next = t.x[ring[i - 1]] - t.x[v], t.x[ring[(i + 1) % len(ring)]] - t.x[v]
    corner = np.degrees(np.arctan2(d_prev[1], d_prev[0]) - np.arctan2(d_next[1], d_next[0]))
    return t, cell, float(corner % 360.0)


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


# --- the outline: a crack in the boundary closing ---------------------------------------------
@ti.kernel
def _device_outline(s: ti.template(), far: ti.types.ndarray(), search: ti.i32):
    """``physics.outline_far`` of every junction, from the outline's links or (``search``)
    from each end's half-edges, as where an end touches the outside twice."""
    for e in range(s.ctrl[N_E]):
        s.length[e] = (s.x[s.he_org[2 * e + 1]] - s.x[s.he_org[2 * e]]).norm()
        physics.outline_links(s, e)
        if search != 0:
            s.e_onext[e] = -1
            s.e_oprev[e] = -1
    for e in range(s.ctrl[N_E]):
        far[e] = physics.outline_far(s, e)


def _cracked(corner=CORNER):
    """A 7 × 7 hexagonal patch in which a boundary side v→u ending at a two-fold corner u is
    swung (and shortened) through the outside to within ``corner`` degrees of v's other
    boundary side v→p: the outline has a ``corner``° corner at v, a crack about to close.
    Returns the tissue, the swung side's junction, v and u."""
    t = hexagonal_patch(7, 7)
    bnd, deg, dest, face = t.vertex_boundary(), t.vertex_degree(), t.he_dest(), t.he_face
    rows = t.vertex_outgoing_rows(np.arange(t.n_vertices))
    for v in np.flatnonzero(bnd & (deg == 3)):
        arms = rows[v][rows[v] >= 0]
        to_p = [int(h) for h in arms if face[h] < 0]  # the outside on its left
        to_u = [int(h) for h in arms if face[h ^ 1] < 0]
        if len(to_p) == 1 and len(to_u) == 1 and deg[dest[to_u[0]]] == 2:
            break
    u, p = int(dest[to_u[0]]), int(dest[to_p[0]])
    dp = t.x[p] - t.x[v]
    ang = np.arctan2(dp[1], dp[0]) + np.radians(corner)
    t.x[u] = t.x[v] + 0.6 * np.hypot(*dp) * np.array([np.cos(ang), np.sin(ang)])
    t.validate(unfolded=True)
    return t, to_u[0] >> 1, int(v), u


def test_the_host_finds_the_closing_crack():
    t, e, v, u = _cracked()
    far = pinched_outline(t, THRESHOLD, 0.02)
    assert np.flatnonzero(far >= 0).tolist() == [e]
    assert far[e] == u  # the swung side's far end from the corner
    assert (pinched_outline(t, CORNER * 0.9, 0.02) < 0).all()
    assert (pinched_outline(t, 0.0, 0.02) < 0).all()
    assert (pinched_outline(t, THRESHOLD, 1.0) < 0).all()  # a side shorter than l_T1 is short
    # the cells' corners are all wide: the crack is the outline's alone
    assert (pinched_corners(t, THRESHOLD)[0] < 0).all()


@pytest.mark.parametrize("search", [0, 1], ids=["links", "search"])
@pytest.mark.parametrize("mesh", ["cracked", "squashed hexagons, 30°"])
def test_device_outline_equals_host_outline(mesh, search):
    if mesh == "cracked":
        t, threshold = _cracked()[0], THRESHOLD
    else:  # y × 0.15 makes the zigzag outline's 120° corners ≈ 25°; jitter breaks the ties
        t, threshold = hexagonal_patch(7, 7), 30.0
        t.x[:, 1] *= 0.15
        t.x += np.random.default_rng(5).normal(0.0, 0.02, t.x.shape)
        t.validate(unfolded=True)
    host = pinched_outline(t, threshold, ModelParams().l_T1)
    assert (host >= 0).sum() >= (1 if mesh == "cracked" else 9)
    sim = Simulation(t, ModelParams(noise=0.0, min_corner=threshold),
                     options=RunOptions(arch=ARCH))
    dev = np.zeros(t.n_edges, np.int64)
    _device_outline(sim.state, dev, search)
    sim.close()
    np.testing.assert_array_equal(dev, host)


@pytest.mark.parametrize("device_t1", [True, False], ids=["device", "host"])
def test_a_closing_crack_collapses_onto_the_far_end(device_t1):
    t, e, v, u = _cracked()
    x_far = t.x[u].copy()
    sim = _sim(t, THRESHOLD, device_t1)
    sim.run(steps=1)
    ev = sim.events.array
    assert ev["kind"].tolist() == [COLLAPSE]
    assert set(ev["cells"][0][:2].tolist()) == set(t.edge_cells()[e].tolist())
    sim.snapshot()
    tissue = sim.tissue
    assert tissue.n_vertices == t.n_vertices - 1
    # the merged vertex, of degree 3 (a two-fold corner merged in), stays by the far end
    merged = int(np.argmin(np.hypot(*(tissue.x - x_far).T)))
    assert np.hypot(*(tissue.x[merged] - x_far)) < 0.01
    assert tissue.vertex_degree()[merged] == 3
    tissue.validate(unfolded=True)
    assert (pinched_outline(tissue, THRESHOLD, 0.02) < 0).all()
    sim.close()


def test_the_rule_off_leaves_the_crack():
    sim = _sim(_cracked()[0], 0.0)
    sim.run(steps=1)
    assert len(sim.events) == 0
    sim.close()
