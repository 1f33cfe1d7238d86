"""Observers: what a simulation hands its state to while it runs.

An observer is anything with an ``every`` (a positive int) and the three calls of
:class:`Observer`; the recorder (:class:`t1taichi.io.Recorder`), the sweep's
frame collector and :class:`ProgressObserver` are observers.  A :class:`Schedule` holds a
simulation's observers and fires each after every step whose number is a multiple of its
``every``, and once more at the end of a phase for those that have not seen its last state.

An observer that reads nothing of the simulation but ``snapshot()``, ``step``, ``t``,
``phase`` and ``events`` may say so with a true ``frames_only`` attribute (the recorder and the
sweep's frame collector do).  The simulation may then hand it a
:class:`FrameView` instead of itself: a frame the engine kept on the device while it went on
stepping (the serial engine's frame ring, :func:`t1taichi.engine.steppers.ring_frame`), with
the time, phase and event log of that step.  Such observers are called a batch of steps late,
in the order of their steps, and the run no longer stops at their steps, which is most of what
recording frames used to cost.  The ring serves them when every frames-only observer's
``every`` is a multiple of the smallest one (the ring then holds no frame nobody asked for);
otherwise they are called as the others are.

Examples
--------
>>> class Count:
...     every = 10
...     def __init__(self): self.steps = []
...     def start(self, sim): pass
...     def __call__(self, sim): self.steps.append(sim.step)
...     def close(self): pass
>>> from t1taichi.mesh import hexagonal_patch
>>> from t1taichi import Simulation, RunOptions
>>> sim = Simulation(hexagonal_patch(), options=RunOptions(arch="cpu"), observers=[Count()])
>>> sim.run(steps=25)
>>> sim.observers[0].steps
[10, 20]
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

__all__ = ["Observer", "Schedule", "FrameView", "ProgressObserver"]


@runtime_checkable
class Observer(Protocol):
    """What a simulation calls: ``start`` once when attached, the observer itself after the
    steps its ``every`` selects, ``close`` at the end of the simulation's life."""

    every: int

    def start(self, sim) -> None:
        """Called once when attached, with the state at that moment."""

    def __call__(self, sim) -> None:
        """Called after a step whose number is a multiple of ``every``."""

    def close(self) -> None:
        """Release resources."""


class Schedule:
    """The observers of one simulation and the step each last saw.

    ``observers`` is a plain list (removing an observer from it detaches it).
    """

    def __init__(self):
        self.observers: list[Observer] = []
        self._last_fired: dict[int, int] = {}

    def add(self, obs: Observer, sim) -> None:
        """Attach ``obs``: its ``start`` sees the current state, which then counts as seen."""
        every = int(getattr(obs, "every", 1))
        if every < 1:
            raise ValueError(f"observer {obs!r} has every = {every}: expected >= 1")
        self.observers.append(obs)
        obs.start(sim)
        self._last_fired[id(obs)] = sim.step

    def remove(self, obs: Observer) -> None:
        """Detach ``obs`` (without closing it)."""
        self.observers = [o for o in self.observers if o is not obs]

    def ring_every(self) -> int:
        """Steps between the frames the frames-only observers need: the smallest ``every``
        of theirs when the others are multiples of it, else 0 (as when none has
        ``frames_only``)."""
        every = [obs.every for obs in self.observers if _frames_only(obs)]
        if not every or any(e % min(every) for e in every):
            return 0
        return min(every)

    def steps_to_next(self, step: int, ring: bool = False) -> int:
        """Steps from ``step`` to the next one on which an observer fires (≥ 1); ``ring``:
        not counting the frames-only observers (the engine keeps their frames)."""
        return min((obs.every - step % obs.every for obs in self.observers
                    if not (ring and _frames_only(obs))), default=1 << 62)

    def fire_frames(self, sim, frames) -> None:
        """Hand the frames-only observers due at each frame's step its :class:`FrameView`
        (``frames``: ``(step, frame, n_events)`` oldest first, from
        :meth:`~t1taichi.engine.device.DeviceTissue.take_ring_frames`)."""
        for step, frame, n_events in frames:
            view = None
            for obs in self.observers:
                if (_frames_only(obs) and step % obs.every == 0
                        and self._last_fired.get(id(obs)) != step):
                    self._last_fired[id(obs)] = step
                    view = view or FrameView(sim, frame, n_events)
                    obs(view)

    def fire(self, sim, final: bool = False) -> None:
        """Call the observers due at ``sim.step`` (``final``: every one that has not seen it)."""
        for obs in self.observers:
            due = final or sim.step % obs.every == 0
            if due and self._last_fired.get(id(obs)) != sim.step:
                self._last_fired[id(obs)] = sim.step
                obs(sim)

    def seen(self, step: int) -> None:
        """Count ``step`` as seen by every observer (after a restore)."""
        self._last_fired = {id(obs): step for obs in self.observers}

    def close(self) -> None:
        """Close every observer."""
        for obs in self.observers:
            obs.close()


def _frames_only(obs) -> bool:
    return bool(getattr(obs, "frames_only", False))


class FrameView:
    """A past state of a simulation, as a frames-only observer sees it.

    Parameters
    ----------
    sim : Simulation
        The simulation the frame comes from (for its event log; the rest is the frame's).
    frame : dict
        The snapshot (:meth:`Simulation.snapshot` layout).  Every observer of this step gets
        the same arrays: read them, do not modify them in place.
    n_events : int
        The length of the event log at the frame's step.

    Attributes
    ----------
    step : int
    t : float
        Simulated time (t*).
    phase : int
    events : t1taichi.events.EventLog
        The simulation's log as it was at ``step`` (its first ``n_events`` records, shared).
    """

    def __init__(self, sim, frame: dict, n_events: int):
        self._frame = frame
        self.step, self.t, self.phase = frame["step"], frame["t"], frame["phase"]
        self.events = sim.events.prefix(n_events)

    def snapshot(self) -> dict:
        """The frame."""
        return self._frame

    def __repr__(self) -> str:
        return f"<FrameView step {self.step}, t = {self.t:g}>"


class ProgressObserver:
    """A :class:`~t1taichi.progress.PhaseProgress` bar fed by a running simulation.

    Parameters
    ----------
    label : str
        The bar's name (``"pull"``, ``"active"``, ``"run"``).
    sim : Simulation
        The simulation (its time now is the bar's zero).
    steps : int
        Steps the bar covers.
    every : int
        Steps between updates.
    """

    def __init__(self, label: str, sim, steps: int, every: int):
        from t1taichi.progress import PhaseProgress

        self.every = max(1, int(every))
        self._t_start = sim.t
        self.bar = PhaseProgress(label, total_t=steps * sim.dt)

    def start(self, sim) -> None:
        """Nothing to show yet."""

    def __call__(self, sim) -> None:
        self.bar.update(sim.t - self._t_start, sim.step)

    def close(self) -> None:
        """Close the bar."""
        self.bar.close()
