"""The serial engine's frame ring (steppers.ring_frame, observers.FrameView).

Frames-only observers get frames the engine kept on the device while it went on stepping; they
must be exactly the frames an observer that stops the run at every one of its steps takes, with
the event log as it was at each step, through device collapses, splits and guard errors.
"""

from pathlib import Path

import numpy as np
import pytest

from t1taichi.errors import SimulationError
from t1taichi.events import EventLog
from t1taichi.observers import FrameView, Schedule
from t1taichi.scenes import load_scene
from tests.test_t1pass import _setup

SCENE = Path(__file__).resolve().parents[2] / "demos" / "scenes" / "fig2_authors.toml"


class Frames:
    """Keeps every frame it is handed, the length of the event log then, and what it got."""

    def __init__(self, every, frames_only):
        self.every, self.frames_only = every, frames_only
        self.frames, self.n_events, self.views = [], [], 0

    def start(self, sim):
        pass

    def __call__(self, sim):
        self.frames.append(sim.snapshot())
        self.n_events.append(len(sim.events))
        self.views += isinstance(sim, FrameView)

    def close(self):
        pass


def _same_frames(a, b):
    assert [f["step"] for f in a.frames] == [f["step"] for f in b.frames]
    for fa, fb in zip(a.frames, b.frames, strict=True):
        assert fa.keys() == fb.keys()
        for key in fa:
            assert np.array_equal(fa[key], fb[key]), (fa["step"], key)
    assert a.n_events == b.n_events


def test_ring_frames_are_the_frames_of_an_observer_that_stops_the_run():
    """A collapse that splits straight back on the device at the first steps, then steps with
    no topology change: frames of the ring, and of the host where the device changed the
    topology, equal those of an observer that ends a batch at each of its steps."""
    plain, ringed = Frames(5, frames_only=False), Frames(5, frames_only=True)
    coarse = Frames(15, frames_only=True)        # a second one: the ring keeps every 5th step
    for obs in ((plain,), (ringed, coarse)):
        sim, _ = _setup(central_myosin=[0.7, 0.9], central_l0=1.0)
        for o in obs:
            sim.add_observer(o)
        sim.run(steps=200)
        assert len(sim.events) >= 2              # the collapse and the backward split
        sim.close()
    _same_frames(plain, ringed)
    assert [f["step"] for f in coarse.frames] == list(range(15, 201, 15))
    assert plain.views == 0
    assert 0 < ringed.views < len(ringed.frames)  # after the device's events: the host's


def test_a_guard_error_leaves_the_ring_frames_before_it_and_the_last_good_state():
    """The hexagonal scene at dt = 0.1 with ``local_dt = "error"`` stops when the shrinking
    central junction's stability limit falls below dt, in the middle of a batch (3139 steps in,
    after batches the full ring ended): the frames-only observer gets the frames of an observer
    that stops the run at each of its steps, then the last good state."""
    steps = []
    observers = (Frames(7, frames_only=False), Frames(7, frames_only=True))
    for obs in observers:
        scene = load_scene(SCENE, overrides={"protocol.t_pull": 50.0, "protocol.dt": 0.1,
                                             "run.local_dt": "error"})
        sim = scene.simulation(observers=[obs])
        with pytest.raises(SimulationError) as err:
            sim.run_protocol()
        assert err.value.kind == "local_dt"
        steps.append(sim.step)
        assert obs.frames[-1]["step"] == sim.step and sim.step % 7 != 0
        sim.close()
    assert steps[0] == steps[1] > 7 * 64 * 2
    _same_frames(*observers)
    assert observers[1].views > 0


def test_an_event_log_prefix_is_read_only_and_shares_the_records():
    log = EventLog()
    for step in range(3):
        log.append(step=step, t=0.1 * step, kind=0, vertex=step, cells=(0, 1, 2, 3))
    head = log.prefix(2)
    assert len(head) == 2 and list(head.array["step"]) == [0, 1]
    assert np.shares_memory(head.array, log.array)
    assert len(head.since(1)) == 1
    with pytest.raises(ValueError, match="read-only"):
        head.append(step=9, t=0.9, kind=0, vertex=0, cells=(0, 1, 2, 3))
    with pytest.raises(ValueError, match="prefix of 4"):
        log.prefix(4)


def test_the_ring_serves_frames_only_observers_whose_steps_are_multiples_of_the_smallest():
    sched = Schedule()
    assert sched.ring_every() == 0
    sched.observers = [Frames(5, True), Frames(15, True), Frames(7, False)]
    assert sched.ring_every() == 5               # the plain observer ends batches itself
    assert sched.steps_to_next(10, ring=True) == 4 and sched.steps_to_next(10) == 4
    assert sched.steps_to_next(14, ring=True) == 7 and sched.steps_to_next(14) == 1
    sched.observers = [Frames(4, True), Frames(6, True)]
    assert sched.ring_every() == 0               # a ring every 2 steps would hold unasked frames
