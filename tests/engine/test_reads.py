"""The compact device reads of a host entry give what the whole fields give."""

import numpy as np
import pytest

from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.engine import steppers
from t1taichi.mesh import random_patch
from tests.arch import ARCH
from tests.test_t1pass import _setup


@pytest.mark.parametrize("serial", [True, False])
def test_read_for_pass_mirrors_the_state_and_lists_every_junction_due(serial):
    """x, l0 and myosin as the whole-state read gives them; the junctions due (shorter than
    l_T1, here large enough that > 64 are: the list grows past its first capacity, or a
    pinched corner's side) with their lengths and kept ends, ascending; with the copy loops
    serial (small meshes on a CPU) and parallel (their atomic appends in any order)."""
    t = random_patch(300, seed=5)
    l_T1 = 0.8
    sim = Simulation(t, ModelParams(l_T1=l_T1), Protocol(), RunOptions(arch=ARCH, seed=1))
    default = sim.state.serial_copies
    sim.state.serial_copies = serial  # a compile-time argument of the read kernels
    dyn = sim.device.refresh_and_sync()
    s, t = sim.state, sim.tissue
    # pinched corners' sides as the tension loop marks them: an end to keep, −1 elsewhere
    mark = np.full(s.ecap, -1, np.int32)
    mark[:t.n_edges:7] = t.he_origin[0:2 * t.n_edges:14]
    s.e_keep.from_numpy(mark)
    x, l0, myo = np.zeros_like(t.x), np.zeros_like(t.l0), np.zeros_like(t.myosin)
    got = s.read_for_pass(x, l0, myo, len(sim.t1pass.records), collapses=True)
    for name, a in (("x", x), ("l0", l0), ("myosin", myo)):
        np.testing.assert_array_equal(a, np.asarray(dyn[name], np.float64), err_msg=name)
    keep = s.e_keep.to_numpy()[:t.n_edges].astype(np.int64)
    short = dyn["length"] < dyn["length"].dtype.type(l_T1)
    due = np.flatnonzero(short | (keep >= 0))
    assert np.count_nonzero(short) > 64 and np.count_nonzero(~short & (keep >= 0)) > 10
    np.testing.assert_array_equal(got["due"], due)
    np.testing.assert_array_equal(got["due_length"], dyn["length"][due])
    np.testing.assert_array_equal(got["keep"], np.where(short, -1, keep)[due])
    none = s.read_for_pass(x, l0, myo, 0, collapses=False)
    assert len(none["due"]) == 0
    s.serial_copies = default  # the state goes back to the pool
    sim.close()


def test_read_parked_gives_the_parked_rows():
    sim, _ = _setup(central_myosin=[0.7, 0.9])  # the short central junction
    s = sim.state
    assert len(s.read_parked()) == 0
    steppers.run_serial(s, sim.features, 1, 0)  # collapses it on the device
    parked = s.read_parked()
    e_park = s.e_park.to_numpy()[:sim.tissue.n_edges]
    live = np.flatnonzero(e_park >= 0)
    assert len(live) == 1
    np.testing.assert_array_equal(parked["junction"], live)
    np.testing.assert_array_equal(parked["step"], e_park[live])
    np.testing.assert_array_equal(parked["angle"], s.park_angle.to_numpy()[live])
    np.testing.assert_array_equal(parked["pair"], s.park_pair.to_numpy()[live])
    sim.close()
