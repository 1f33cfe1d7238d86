"""Collapses and backward splits on the device (t1taichi.engine.flicker).

The device path must be the host path, only cheaper: the same events at the same steps and the
same state to round-off, with no host entry for a collapse that splits straight back.
"""

from pathlib import Path

import numpy as np
import pytest
import taichi as ti
from scipy.spatial import cKDTree

from t1taichi.engine import flicker
from t1taichi.engine.state import N_PARK
from t1taichi.events import BACKWARD, COLLAPSE
from t1taichi.scenes import load_scene
from tests.arch import ARCH
from tests.shared_data import need
from tests.test_t1pass import _setup

SCENE = Path(__file__).resolve().parents[2] / "demos" / "scenes" / "fig7_authors.toml"


def _events(sim):
    ev = sim.events.array
    return [(int(r["step"]), int(r["kind"]), frozenset(int(c) for c in r["cells"][:2]))
            for r in ev]


def _same_state(a, b, tol):
    fa, fb = a.snapshot(), b.snapshot()
    assert len(fa["x"]) == len(fb["x"]) and len(fa["l0"]) == len(fb["l0"])
    dist, _ = cKDTree(fb["x"]).query(fa["x"])
    assert dist.max() <= tol
    assert np.allclose(np.sort(fa["l0"]), np.sort(fb["l0"]), atol=tol, rtol=0)
    assert np.allclose(np.sort(fa["myosin"].ravel()), np.sort(fb["myosin"].ravel()), atol=tol,
                       rtol=0)


def test_collapse_and_backward_split_stay_on_the_device():
    """Phase 1 with the collapsed junction's l0 = 1: it splits straight back.  The device
    does both (no host entry) and ends where the host path ends."""
    dev, _ = _setup(central_myosin=[0.7, 0.9], central_l0=1.0)
    host = _with_options(dev, device_t1=False)
    for sim in (dev, host):
        sim.run(steps=50)
    assert [k for _, k, _ in _events(dev)][:2] == [COLLAPSE, BACKWARD]
    assert _events(dev) == _events(host)
    assert dev.t1pass.host_entries == 0
    assert host.t1pass.host_entries == len(_events(host))
    _same_state(dev, host, 1e-12)


@pytest.mark.parametrize("engine", ["serial", pytest.param("parallel", marks=pytest.mark.slow)])
def test_marks_left_by_an_earlier_run_change_nothing(engine):
    """A pooled device state keeps the marks of the run before it, whose step numbers the
    next run repeats.  With every cell marked "touched" at the collapse's step, but no block
    of cells marked (what a later step of that run leaves), the collapse and its backward
    split on a 158-cell patch still give the host path's events and state.  The four cells
    the collapse touches (68, 78, 79, 89) are in the second block of 64 cells, neighbours 57
    and 58 of cell 68 in the first: the parallel engine's block loops must still compute each
    junction of a touched cell again exactly once (the serial engine passes over the mesh)."""
    from t1taichi import ModelParams, Protocol, RunOptions, Simulation
    from t1taichi.mesh import hex_special_junctions, hexagonal_patch
    from tests.test_t1pass import FROZEN, _shorten

    t = hexagonal_patch(15, 11)
    e, _ = hex_special_junctions(t)
    _shorten(t, e)
    t.myosin[2 * e: 2 * e + 2] = [0.7, 0.9]
    t.l0[e] = 1.0

    def sim(**kw):
        return Simulation(t, ModelParams(beta=0.8, **FROZEN), Protocol(),
                          RunOptions(arch=ARCH, max_move=5.0, engine=engine, seed=3, **kw))

    probe = sim()
    probe.run(steps=50)
    collapse, cells = [(k, c) for k, kind, c in _events(probe) if kind == COLLAPSE][0]
    assert cells <= {68, 78, 79, 89}
    dev, host = sim(), sim(device_t1=False)
    s = dev.device.state
    s.c_touched.fill(collapse)
    s.blk_touched.fill(-1)
    for run in (dev, host):
        run.run(steps=50)
    assert [k for _, k, _ in _events(dev)][:2] == [COLLAPSE, BACKWARD]
    assert _events(dev) == _events(probe) == _events(host)
    _same_state(dev, probe, 0.0)
    _same_state(dev, host, 1e-12)


def _with_options(sim, **kw):
    """A simulation of the same (not yet run) set-up with other run options."""
    from t1taichi import Simulation

    return Simulation(sim.tissue, sim.params, sim.protocol, sim.options.replace(**kw),
                      cell_params=dict(sim.cell_params))


@pytest.mark.slow
def test_flickering_patch_same_events_and_state_as_the_host_path():
    """The authors' 615-cell patch without noise under the SPEC §3 T1 test: one four-fold
    vertex flickers (≈ 390 collapse-backward pairs in 200 t*, docs/MODEL.md).  Device and host
    paths log the same events and end in the same state; the device path enters the host
    only for what changes neighbours."""
    need("ajm_random_40x40.json")
    runs = {}
    for device in (True, False):
        scene = load_scene(SCENE, overrides={"model.noise": 0.0, "model.t1_rule": "spec",
                                             "run.device_t1": device, "run.arch": ARCH})
        sim = scene.simulation()
        sim.run(steps=scene.protocol.n_pull_steps())
        sim.set_phase(2)
        sim.run(steps=20_000)
        runs[device] = sim
    dev, host = runs[True], runs[False]
    ev = _events(dev)
    assert sum(k == BACKWARD for _, k, _ in ev) > 300
    assert ev == _events(host)
    assert dev.t1pass.host_entries < 0.05 * host.t1pass.host_entries
    _same_state(dev, host, 1e-12)


@ti.kernel
def _park_both_unpark(s: ti.template(), e1: ti.i32, e2: ti.i32, first_back: ti.i32):
    """Park junctions e1 then e2 (reported shorter than l_T1), then split both back,
    ``first_back`` first."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        for e in ti.static((e1, e2)):
            s.length[e] = 0.0
            flicker.park(s, e, 10)
        for e in ti.static((e1, e2)):
            s.park_pair[e] = 0
            s.park_dir[e] = ti.Vector([1.0, 0.0])
        if first_back == e1:
            flicker.unpark(s, e1, 11)
            flicker.unpark(s, e2, 11)
        else:
            flicker.unpark(s, e2, 11)
            flicker.unpark(s, e1, 11)


@pytest.mark.parametrize("park_order", ["ascending", "descending"])
@pytest.mark.parametrize("back", ["first parked first", "last parked first"])
def test_two_sides_of_a_cell_parked_and_split_back_in_any_order(park_order, back):
    """A cell's row is whole and in order again whatever the order of the two backward
    splits (a remembered place in the row goes stale when another side leaves first)."""
    from t1taichi import ModelParams, RunOptions, Simulation
    from t1taichi.mesh import hexagonal_patch

    t = hexagonal_patch(7, 7)
    bnd = t.vertex_boundary()
    ev = t.edge_vertices()
    c = 24  # an inner cell: two opposite sides, away from the boundary, share no vertex
    sides = [int(h) >> 1 for h in t.cell_hedges_rows([c], 8)[0] if h >= 0]
    e1, e2 = sides[0], sides[3]
    assert not bnd[ev[[e1, e2]]].any() and not set(ev[e1]) & set(ev[e2])
    if park_order == "descending":
        e1, e2 = e2, e1
    sim = Simulation(t, ModelParams(noise=0.0), options=RunOptions(arch=ARCH))
    s = sim.state
    _park_both_unpark(s, e1, e2, e1 if back == "first parked first" else e2)
    assert int(s.ctrl[N_PARK]) == 0
    dev = s.c_he.to_numpy()[:t.n_cells]
    ns = s.c_ns.to_numpy()[:t.n_cells]
    host = t.cell_hedges_rows(np.arange(t.n_cells), s.maxs)
    for k in range(t.n_cells):
        a, b = dev[k][:ns[k]].tolist(), host[k][host[k] >= 0].tolist()
        assert any(a[i:] + a[:i] == b for i in range(len(a))), f"cell {k}: {a} vs {b}"
    sim.close()


def test_repark_puts_back_the_parked_topology():
    """What a guard's replay from a batch start relies on: the host mirror's topology uploaded
    and the batch-start parked junctions parked again give the device's topology back."""
    from t1taichi.engine import steppers

    sim, _ = _setup(central_myosin=[0.7, 0.9])  # the short central junction
    s = sim.state
    steppers.run_serial(s, sim.features, 1, 0)  # collapses it on the device
    parked = s.read_parked()
    assert len(parked) == 1
    names = ("v_out", "v_deg", "he_org", "he_face", "c_ns", "e_park", "park_row")
    before = {n: getattr(s, n).to_numpy() for n in names}
    rows = s.c_he.to_numpy()
    sim.device.upload_topology()
    assert int(s.ctrl[N_PARK]) == 0
    flicker.repark(s, parked["junction"], parked["step"], parked["angle"])
    assert int(s.ctrl[N_PARK]) == 1
    for n in names:
        np.testing.assert_array_equal(getattr(s, n).to_numpy(), before[n], err_msg=n)
    np.testing.assert_array_equal(s.c_he.to_numpy(), rows)
    np.testing.assert_array_equal(s.park_angle.to_numpy()[parked["junction"]],
                                  parked["angle"])
    sim.close()
