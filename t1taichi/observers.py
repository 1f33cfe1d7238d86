"""Observers: what a simulation hands its state to while it runs.

An observer is anything with an ``every`` (a positive int) and the three calls of
:class:`Observer`; the recorder (:class:`t1taichi.io.Recorder`), the sweep's
frame collector and :class:`ProgressObserver` are observers.  A :class:`Schedule` holds a
simulation's observers and fires each after every step whose number is a multiple of its
``every``, and once more at the end of a phase for those that have not seen its last state.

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

__all__ = ["Observer", "Schedule", "ProgressObserver"]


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

    def steps_to_next(self, step: int) -> int:
        """Steps from ``step`` to the next one on which an observer fires (≥ 1)."""
        return min((obs.every - step % obs.every for obs in self.observers), default=1 << 62)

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
