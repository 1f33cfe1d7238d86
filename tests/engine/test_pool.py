"""The device-state pool (t1taichi.engine.state.StatePool).

Every kernel compiles once per state object, so a simulation that could reuse a free state but
gets a new one costs seconds of compilation.  These tests hold the pool to reusing states.
"""

import gc

import numpy as np
import pytest

from t1taichi import ModelParams, RunOptions, Simulation
from t1taichi.engine.state import MIN_FF_CAPACITY, POOL
from t1taichi.events import COLLAPSE
from t1taichi.mesh import hexagonal_patch
from tests.arch import ARCH


@pytest.fixture
def empty_pool():
    """The pool without the free states earlier tests of this process left in it."""
    saved = POOL._free[:]
    POOL._free.clear()
    yield POOL
    POOL._free.extend(s for s in saved if s not in POOL._free)


def _sim(columns=7, rows=5):
    return Simulation(hexagonal_patch(columns, rows), ModelParams(),
                      options=RunOptions(arch=ARCH, seed=1))


def test_a_dropped_simulation_in_a_reference_cycle_gives_its_state_back(empty_pool):
    first = _sim()
    state = first.device.state
    first.me = first            # a reference cycle: dropping it does not free it at once
    del first
    gc.disable()                # only the pool's own collection may free it
    try:
        second = _sim()
    finally:
        gc.enable()
    assert second.device.state is state
    second.close()


def test_meshes_that_need_more_four_fold_records_reuse_a_small_mesh_state(empty_pool):
    small = _sim(3, 3)          # 16 four-fold records asked for
    state = small.device.state
    assert state.ffcap == MIN_FF_CAPACITY
    small.close()
    larger = _sim(15, 11)       # the hexagonal scene (158 cells): 32 asked for
    assert larger.device.state is state
    larger.close()


def test_the_oldest_free_state_is_handed_out_first(empty_pool):
    first, second = _sim(), _sim()           # both alive: two states
    assert first.device.state is not second.device.state
    state = first.device.state
    second.close()
    first.close()                            # freed last: the free list ends with it
    again = _sim()
    assert again.device.state is state       # the state whose kernels were compiled first
    again.close()


def _collapsing_patch():
    """A 775-cell hexagonal patch with every interior horizontal junction (729, one per
    vertex pair) shortened to 0.01 a: they all collapse at the first step, and the four-fold
    vertices split again at the next one."""
    t = hexagonal_patch(31, 25)
    ev, ec = t.edge_vertices(), t.edge_cells()
    d = t.x[ev[:, 1]] - t.x[ev[:, 0]]
    for e in np.flatnonzero((np.abs(d[:, 1]) < 1e-6) & (ec >= 0).all(axis=1)):
        a, b = t.he_origin[2 * e], t.he_origin[2 * e + 1]
        mid, u = 0.5 * (t.x[a] + t.x[b]), d[e] / np.linalg.norm(d[e])
        t.x[a], t.x[b] = mid - 0.005 * u, mid + 0.005 * u
    t.x += 1e-3 * np.random.default_rng(0).standard_normal(t.x.shape)
    return t


@pytest.mark.slow
def test_a_pass_that_outgrows_the_state_goes_on_as_in_a_state_large_enough(empty_pool):
    """729 four-fold records do not fit the first state (256 records): the pass moves
    the simulation to a larger state, taken when the collapses had shrunk the mesh; the splits
    that follow must fit it, and the run is the one of a state large enough from the start."""
    frozen = ModelParams(tau_m=1e12, tau_v=1e12, noise=0.0, f_pull=0.0)
    opts = RunOptions(arch=ARCH, validate_topology=True, max_move=5.0, device_t1=False)
    runs = []
    for premade in (False, True):
        empty_pool._free.clear()     # not the states of the first run
        if premade:                  # a free state with room for every record
            Simulation(hexagonal_patch(61, 49), frozen, options=opts).close()
        sim = Simulation(_collapsing_patch(), frozen, options=opts)
        first = sim.device.state
        sim.run(steps=3)
        assert (sim.device.state is not first) is not premade
        kinds = sim.events.array["kind"]
        assert np.count_nonzero(kinds == COLLAPSE) == 729 and len(kinds) == 2 * 729
        sim.tissue.validate()
        runs.append((sim.events.array.copy(), sim.snapshot()["x"]))
        sim.close()
    (ev_a, x_a), (ev_b, x_b) = runs
    assert np.array_equal(ev_a[["step", "kind", "vertex"]], ev_b[["step", "kind", "vertex"]])
    assert np.array_equal(x_a, x_b)
