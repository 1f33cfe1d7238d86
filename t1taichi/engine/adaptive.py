"""Adaptive time steps on a dyadic grid (``Protocol.dt_min``; docs/ACCURACY.md).

An adaptive step is dt = dt_min · 2**k for a level k in [0, K], where dt = dt_min · 2**K is the
scene's step; the step counter counts ticks of dt_min.  The device chooses k at every step
(:func:`choose_step`, a few scalar operations between the force loop and the moves), from the
current state alone:

* the local vertex limit ζ l/T of every tense junction not shorter than l_T1 — the mode in
  which its two ends move across it (docs/STABILITY.md) — reduced in the tension loop;
* with ``integrator = "euler"``, the myosin limit 2 τ_m / (z (1 + F(T))) of each side, a bound
  of the per-cell limit 2 τ_m / λ_max(𝟙𝟙ᵀ + z diag F) (:mod:`t1taichi.engine.stability`);
* with T1s on, the time the soonest shrinking junction takes to reach l_T1 at its current
  rate (:func:`aim_at_collapse`): the steps shrink towards a collapse, which then lands on
  a step of dt_min instead of one of the bulk step;
* the largest move: dt |F|_max / ζ ≤ ``dt_move`` (by default ``dt_safety · max_move · l_T1``,
  so the jump guard never fires);
* the host's cap (:class:`StepGrid`): dt_max, and ``dt_safety`` times the bulk vertex limit
  2ζ/λ_max of the scene's initial tissue (Lanczos) and, for Euler in phase 2, 2τ_v;

each local limit times ``dt_safety``.  Then the step must start on a multiple of its own length
in ticks and must not pass the batch's goal, so recorded frames, the phase switch and the end
of a run land on exact times, and the step is a node of the dyadic tree that defines the
noise (:func:`t1taichi.engine.rng.tree_pair`): whatever the levels chosen, the increments are
those of one Brownian path, the path of a fixed-step run at dt.

The choice has no memory (no error history, no growth limit): it is a function of the state,
the step counter and the goal, so a replay after a guard error, a resumed run and a run with
other observers (whose ``every`` counts steps of dt, i.e. multiples of 2**K ticks) choose the
same steps.  A step at dt_min above a local limit is noted like a fixed step
(``par[P_DT_LOCAL]``; the run warns once).

A run whose cap and limits never bind takes k = K at every step and is bit-identical to the
fixed-step run at dt (tested).
"""


import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from t1taichi.engine import physics
from t1taichi.engine.state import (
    ERR_LOCAL_DT,
    I_LEVELS,
    I_LOCAL_HALT,
    I_MAX_LEVEL,
    LEVEL,
    MAX_LEVELS,
    P_DECAY_M,
    P_DECAY_V,
    P_DT,
    P_DT_CAP,
    P_DT_LOCAL,
    P_FMAX,
    P_HIT,
    P_LIM,
    P_LT1,
    P_MAXMOVE,
    P_MOVE,
    P_SAFETY,
    P_TICK,
    P_ZETA,
)

__all__ = ["StepGrid", "grid_for", "choose_step", "start_step", "aim_at_collapse",
           "move_too_long"]


@dataclass(frozen=True)
class StepGrid:
    """The time steps of one phase: a fixed dt, or the dyadic levels of an adaptive step.

    Attributes
    ----------
    tick : float
        One tick of the step counter (t*): the fixed dt, or dt_min.
    levels : int
        K: the largest step is ``tick · 2**K`` (0 for fixed steps).
    adaptive : bool
        Whether the device chooses the level of every step.
    max_level : int
        The level of dt_max (≤ levels).
    safety : float
        Fraction of every local stability limit an adaptive step may take.
    cap : float
        The host's cap on dt (t*): bulk stability limits times the safety factor (inf: none).
    move : float
        Largest vertex move of one adaptive step (a).
    """

    tick: float
    levels: int = 0
    adaptive: bool = False
    max_level: int = 0
    safety: float = 1.0
    cap: float = math.inf
    move: float = math.inf

    def level_table(self, params) -> np.ndarray:
        """(MAX_LEVELS + 1, 3): dt, exp(−dt/τ_m), exp(−dt/τ_v) of each level (the host's
        ``math.exp``, as for a fixed step)."""
        table = np.zeros((MAX_LEVELS + 1, 3))
        for k in range(self.levels + 1):
            dt = self.tick * 2**k
            table[k] = dt, math.exp(-dt / params.tau_m), math.exp(-dt / params.tau_v)
        return table

    def par(self, params) -> dict[int, float]:
        """The entries of ``par`` that depend on the grid; the step's own dt and decays are
        those of the largest level (an adaptive step overwrites them)."""
        dt, decay_m, decay_v = self.level_table(params)[self.max_level]
        return {P_DT: dt, P_DECAY_M: decay_m, P_DECAY_V: decay_v, P_TICK: self.tick,
                P_DT_CAP: self.cap, P_SAFETY: self.safety, P_MOVE: self.move}

    def ipar(self) -> dict[int, int]:
        """The entries of ``ipar`` that depend on the grid."""
        return {I_LEVELS: self.levels, I_MAX_LEVEL: self.max_level}


def grid_for(protocol, params, options, phase: int, bulk_limit: float = math.inf) -> StepGrid:
    """The step grid of ``phase`` under ``protocol``.

    ``bulk_limit``: the vertex stability limit 2ζ/λ_max of the tissue (t*; inf: unknown), which
    with the safety factor caps an adaptive step.
    """
    tick = protocol.tick(phase)
    if protocol.dt_min is None:
        return StepGrid(tick=tick)
    safety = protocol.dt_safety
    cap = safety * bulk_limit
    if phase == 2 and options.integrator == "euler":
        cap = min(cap, safety * 2.0 * params.tau_v)
    move = protocol.dt_move if protocol.dt_move is not None else \
        safety * options.max_move * params.l_T1
    return StepGrid(tick=tick, levels=protocol.levels, adaptive=True,
                    max_level=protocol.max_level, safety=safety, cap=cap, move=move)


@ti.func
def start_step(s: ti.template()):
    """Clear the step's reductions (smallest local limit, largest force, soonest collapse)."""
    s.par[P_LIM] = ti.math.inf
    s.par[P_FMAX] = 0.0
    s.par[P_HIT] = ti.math.inf


@ti.func
def aim_at_collapse(s: ti.template(), e: ti.i32):
    """Reduce into ``par[P_HIT]`` the time junction e (not parked, not shorter than l_T1)
    takes to shrink to l_T1 at its current rate dl/dt = l̂ · (F_b − F_a)/ζ (after the force
    loop), so that the step ends before the collapse it would pass: the steps shrink towards
    the crossing, and the T1 lands within a step of dt_min of it rather than of the bulk
    step."""
    l = s.length[e]
    if s.e_park[e] < 0 and l >= s.par[P_LT1]:
        a = s.he_org[2 * e]
        b = s.he_org[2 * e + 1]
        rate = (s.x[b] - s.x[a]).dot(s.force[b] - s.force[a]) / (l * s.par[P_ZETA])
        if rate < 0.0:
            ti.atomic_min(s.par[P_HIT], (l - s.par[P_LT1]) / -rate)


@ti.func
def choose_step(s: ti.template(), step: ti.i64, goal: ti.i64) -> ti.i64:
    """Choose this step's level from the reductions of the tension and force loops; set dt and
    the decays of ``par`` and ``ctrl[LEVEL]``; return the step's length in ticks."""
    cap = ti.min(s.par[P_DT_CAP], s.par[P_SAFETY] * s.par[P_LIM], s.par[P_HIT])
    fmax = s.par[P_FMAX]
    if fmax > 0.0:
        cap = ti.min(cap, s.par[P_MOVE] * s.par[P_ZETA] / fmax)
    k = s.ipar[I_MAX_LEVEL]
    while k > 0:
        n = ti.i64(1) << k
        if s.lvl[k, 0] <= cap and step % n == 0 and step + n <= goal:
            break
        k -= 1
    if s.lvl[k, 0] > s.par[P_LIM]:  # even dt_min is above a local limit: noted (or an error)
        ti.atomic_min(s.par[P_DT_LOCAL], s.par[P_LIM])
        if s.ipar[I_LOCAL_HALT] != 0:  # no element: the host finds the junction
            physics.flag_error(s, ERR_LOCAL_DT, step, 2**31 - 1)
    s.ctrl[LEVEL] = k
    s.lvl_count[k] += 1
    s.par[P_DT] = s.lvl[k, 0]
    s.par[P_DECAY_M] = s.lvl[k, 1]
    s.par[P_DECAY_V] = s.lvl[k, 2]
    physics.set_mobility(s)
    return ti.i64(1) << k


@ti.func
def move_too_long(s: ti.template()) -> ti.i32:
    """Whether the chosen dt moves the fastest vertex further than the jump guard allows
    (only when even dt_min does; :func:`t1taichi.engine.physics.jump_guard` names it)."""
    return s.par[P_DT] * s.par[P_FMAX] > s.par[P_ZETA] * s.par[P_MAXMOVE] * s.par[P_LT1]

