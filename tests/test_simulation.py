"""The run loop: observers on their steps, the end of each phase, progress, readers, restore."""

import numpy as np
import pytest

from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.engine import state as st
from t1taichi.errors import InputError
from t1taichi.mesh import hexagonal_patch
from t1taichi.observers import Observer, ProgressObserver, Schedule
from tests.arch import ARCH


class Log:
    """An observer noting the step and phase of every call."""

    def __init__(self, every):
        self.every = every
        self.calls, self.started, self.closed = [], [], False

    def start(self, sim):
        self.started.append(sim.step)

    def __call__(self, sim):
        self.calls.append((sim.step, sim.phase))

    def close(self):
        self.closed = True


def _sim(**kw):
    pr = Protocol(t_pull=0.5, t_active=0.7, dt=0.1, dt_pull=0.1)
    return Simulation(hexagonal_patch(n_columns=5, n_rows=5), ModelParams(beta=0.5), pr,
                      RunOptions(arch=ARCH, **kw))


def test_observers_fire_on_their_steps_and_at_the_end_of_each_phase():
    a, b = Log(every=2), Log(every=3)
    sim = _sim(batch_steps=4)
    for obs in (a, b):
        sim.add_observer(obs)
    assert isinstance(a, Observer)
    sim.run_protocol()
    # 5 pull steps, then 7 active ones: steps 5 and 12 end the phases
    assert a.started == b.started == [0]
    assert a.calls == [(2, 1), (4, 1), (5, 1), (6, 2), (8, 2), (10, 2), (12, 2)]
    assert b.calls == [(3, 1), (5, 1), (6, 2), (9, 2), (12, 2)]
    sim.close()
    assert a.closed and b.closed


def test_an_observer_with_every_below_one_is_refused_and_not_attached():
    sim = _sim()
    with pytest.raises(ValueError, match="every = 0"):
        sim.add_observer(Log(every=0))
    assert sim.observers == []


def test_run_by_time_rounds_to_steps_and_refuses_bad_requests():
    sim = _sim()
    sim.run(t=0.29)
    assert sim.step == 3
    with pytest.raises(ValueError, match="exactly one"):
        sim.run()
    with pytest.raises(ValueError, match="negative"):
        sim.run(steps=-1)


def test_progress_bar_is_attached_for_the_run_only(capsys):
    sim = _sim()
    sim.run(steps=20, progress="pull")
    assert sim.observers == []
    err = capsys.readouterr().err
    assert err.count("pull:") == 10  # a line per tenth outside a terminal


def test_schedule_counts_steps_to_the_next_observer():
    sched = Schedule()
    assert sched.steps_to_next(7) > 10**9
    sched.observers = [Log(every=5), Log(every=3)]
    assert sched.steps_to_next(7) == 2
    assert sched.steps_to_next(9) == 1


def test_progress_observer_measures_from_its_start():
    sim = _sim()
    sim.run(steps=3)
    bar = ProgressObserver("run", sim, steps=10, every=2)
    assert bar.every == 2 and bar.bar.total_t == pytest.approx(1.0)
    bar.close()


def test_readers_leave_the_halt_flags_as_they_were():
    """snapshot(), forces() and tensions() evaluate the state without acting on it."""
    sim = _sim()
    sim.run(steps=2)
    s = sim.state
    s.ctrl[st.HALT] = st.HALT_COLLAPSE
    s.ctrl[st.ERR_KIND] = st.ERR_JUMP
    sim.snapshot()
    sim.forces()
    sim.tensions()
    assert int(s.ctrl[st.HALT]) == st.HALT_COLLAPSE
    assert int(s.ctrl[st.ERR_KIND]) == st.ERR_JUMP


def test_restore_of_a_frame_of_another_protocol_changes_nothing():
    sim = _sim()
    sim.run(steps=3)
    frame = sim.snapshot()
    other = _sim()
    other.run(steps=1)
    before = other.snapshot()
    bad = dict(frame, t=123.0)
    with pytest.raises(InputError, match="does not follow this scene's protocol"):
        other.restore(bad)
    assert other.step == 1
    np.testing.assert_array_equal(other.snapshot()["x"], before["x"])
    other.restore(frame)
    assert (other.step, other.t) == (3, pytest.approx(0.3))
    np.testing.assert_array_equal(other.snapshot()["x"], frame["x"])
