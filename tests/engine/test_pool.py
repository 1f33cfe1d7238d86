"""The device-state pool (t1taichi.engine.state.StatePool).

Every kernel compiles once per state object, so a simulation that could reuse a free state but
gets a new one costs seconds of compilation.  These tests hold the pool to reusing states.
"""

import gc

import pytest

from t1taichi import ModelParams, RunOptions, Simulation
from t1taichi.engine.state import MIN_FF_CAPACITY, POOL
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
