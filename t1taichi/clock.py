"""The simulation clock: the step counter and the time of the current phase.

Time is never accumulated: ``t = t0 + (step − step0) · dt``, where ``step0`` and ``t0`` are the
step and time at which the current phase began and ``dt`` is its time step (SPEC §4).

Examples
--------
>>> c = Clock(dt=0.1)
>>> c.step = 30
>>> c.start_phase(2, dt=0.01)
>>> c.step = 130
>>> round(c.t, 12), c.phase
(4.0, 2)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Clock"]


@dataclass
class Clock:
    """Step counter, phase and time step of a simulation.

    Attributes
    ----------
    dt : float
        Time step of the current phase (t*); of an adaptive run, its tick dt_min.
    step : int
        Steps (ticks of an adaptive run) taken since the start of the run (phase 1 included).
    phase : int
        1 (pulling) or 2 (activity).
    step0, t0 : int, float
        Step and time (t*) at which the current phase began.
    """

    dt: float
    step: int = 0
    phase: int = 1
    step0: int = 0
    t0: float = 0.0

    @property
    def t(self) -> float:
        """Simulated time at the current step (t*)."""
        return self.t0 + (self.step - self.step0) * self.dt

    @classmethod
    def resumed(cls, protocol, step: int, phase: int) -> Clock:
        """The clock of ``protocol`` (a :class:`~t1taichi.config.Protocol`) at ``step`` in
        ``phase`` (phase 2 begins after the pull phase's steps)."""
        if phase == 1:
            return cls(dt=protocol.tick(1), step=step, phase=1)
        n1 = protocol.n_pull_steps()
        return cls(dt=protocol.tick(2), step=step, phase=2, step0=n1,
                   t0=0.0 + n1 * protocol.tick(1))

    def time_of(self, step):
        """Time (t*) of a step, or of an array of steps, of the current phase."""
        return self.t0 + (np.asarray(step) - self.step0) * self.dt

    def start_phase(self, phase: int, dt: float) -> None:
        """Begin ``phase`` with time step ``dt`` at the current step and time."""
        if phase not in (1, 2):
            raise ValueError(f"phase = {phase!r} is not accepted: expected 1 or 2")
        self.t0, self.step0 = self.t, self.step
        self.phase, self.dt = phase, float(dt)
