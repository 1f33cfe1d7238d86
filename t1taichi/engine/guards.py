"""What a stability guard that fired means, and which time step would have worked.

The kernels halt a batch when a guard fires (docs/STABILITY.md); the device then goes back to
the last good state (:meth:`~t1taichi.engine.device.DeviceTissue.advance`).  This module turns
that :class:`~t1taichi.engine.device.GuardTrip` into a :class:`~t1taichi.errors.SimulationError`
whose message says what happened, where, and which dt would do: what the failing element itself
needs (a jump, a crossing) and the linear stability limits at the kept state
(:mod:`t1taichi.engine.stability`).  :func:`warn_local_dt` is the one warning: dt above a
tense junction's local limit, which no guard catches.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from t1taichi.errors import SimulationError, StabilityWarning

__all__ = ["guard_error", "suggest_dt", "safe_dt_limits", "warn_local_dt"]


def guard_error(sim, trip) -> SimulationError:
    """The error to raise for ``trip`` (a :class:`~t1taichi.engine.device.GuardTrip`), from
    the forces and stability limits of ``sim`` (a Simulation at the kept state)."""
    from t1taichi.engine.state import P_DT

    name, elem, bad, good = trip.name, trip.element, trip.bad, trip.good
    dt, params, options = sim.dt, sim.params, sim.options
    if sim.device.grid.adaptive:  # the step that failed took the dt chosen for it
        dt = float(sim.state.par[P_DT])
    f = sim.forces() if name in ("jump", "crossing") else None
    step_len = dt / params.zeta
    limit = options.max_move * params.l_T1
    local = None  # the dt that the failing element itself would need
    if name == "jump":
        moves = step_len * np.hypot(f[:, 0], f[:, 1])
        elem = int(np.nanargmax(moves))
        move = float(moves[elem])
        local = 0.8 * dt * limit / move
        what = (f"vertex {elem} would move {move:.3g} a in one step (limit "
                f"max_move·l_T1 = {limit:.3g} a)")
    elif name == "crossing":
        sim.sync_host()
        t = sim.tissue
        ev = t.edge_vertices()
        lv = t.x[ev[:, 1]] - t.x[ev[:, 0]]
        rel = step_len * (f[ev[:, 1]] - f[ev[:, 0]])
        dots = np.einsum("ij,ij->i", lv, lv + rel)
        elem = int(np.argmin(dots))
        length = float(np.hypot(*lv[elem]))
        closing = float(-(rel[elem] @ lv[elem]) / max(length, 1e-300))
        local = 0.5 * dt * length / closing if closing > 0 else dt / 4
        what = (f"the ends of junction {elem} (length {length:.3g} a) would cross in one "
                f"step (they close by {closing:.3g} a)")
        if length < params.l_T1:
            what += ("; it is shorter than l_T1 and may not collapse (a side of a "
                     "triangle, both ends on the boundary, or topology off: "
                     "docs/MODEL.md), so a smaller dt only delays this if it keeps "
                     "contracting")
    elif name == "local_dt":
        T = sim.tensions()  # (the host mirror synced with them)
        length = sim.tissue.edge_lengths()
        with np.errstate(divide="ignore", invalid="ignore"):
            lim = np.where((T > 0) & (length >= params.l_T1), params.zeta * length / T, np.inf)
        elem = int(np.argmin(lim))
        local = 0.9 * float(lim[elem])
        what = (f"dt is above the local stability limit ζ l/T = {lim[elem]:.3g} t* of junction "
                f"{elem} (length {length[elem]:.3g} a, tension {T[elem]:.3g} f*), where its "
                "ends can be thrown back instead of it collapsing (RunOptions.local_dt = "
                "'error'; an adaptive step, dt_min, follows such limits)")
    elif name == "nan":
        what = f"the force on vertex {elem} is NaN" if bad == good else \
            f"cell {elem} has a NaN area"
    elif name == "inverted":
        what = f"cell {elem} inverted (area <= 0)"
    else:
        what = f"myosin of junction {elem} diverged"
    limits = safe_dt_limits(sim)
    suggested, binding = suggest_dt(dt, name, local, limits, options.integrator)
    hint = ""
    if binding:
        hint = "; linear stability at this state: " + ", ".join(
            f"{k.replace('_', ' ')} dt < {limits[k]:.3g}" for k in binding)
        if options.integrator == "euler" and ("myosin" in binding or "rest_length" in binding):
            hint += _exp_hint(sim, dt, local, limits, suggested)
    hint += " (docs/STABILITY.md)"
    return SimulationError(
        f"step {bad} (t = {sim.clock.time_of(bad):.6g}): {what}; the last good state (step "
        f"{good}) is kept; try dt <= {suggested:.3g} (now {dt:g}){hint}", step=bad, kind=name,
        element=elem, suggested_dt=suggested)


def _exp_hint(sim, dt, local, limits, suggested) -> str:
    """For Euler bound by myosin or rest length: what the exponential updates would allow
    (no rest-length limit, a far weaker myosin one)."""
    from t1taichi.engine import stability

    alt = dict(limits, rest_length=math.inf)
    try:
        with np.errstate(all="ignore"):
            alt["myosin"] = stability.myosin_dt_limit(sim.tissue, sim.tensions(), sim.params,
                                                      "exp")
    except Exception:  # as in safe_dt_limits
        alt["myosin"] = math.inf
    alt_dt, _ = suggest_dt(dt, "any", local, alt, "exp")
    if all(v >= dt for v in alt.values()) and local is None:
        return f"; or use integrator='exp', stable at dt = {dt:g} by these limits"
    if alt_dt > 2 * suggested:
        return f"; or use integrator='exp' with dt <= {alt_dt:.3g}"
    return ""


def safe_dt_limits(sim) -> dict:
    """``sim.dt_limits()`` at the kept state, or {} where it cannot be evaluated."""
    try:
        with np.errstate(all="ignore"):
            limits = sim.dt_limits()
    except Exception:  # a diagnostic must not mask the guard's error
        return {}
    return {k: v for k, v in limits.items() if not math.isnan(v)}


def suggest_dt(dt: float, name: str, local: float | None, limits: dict, integrator: str):
    """A dt that would work after a guard error, and the limits below dt that bind.

    ``local`` is what the failing element itself needs (jump, crossing); ``limits`` are the
    linear stability limits at the kept state.  The suggestion is the smallest of ``local``
    and, for each limit below dt (for a myosin error: the myosin limit alone), 0.9 of it —
    of half of it for Euler myosin, where the update then decays without overshoot (an
    overshoot to low myosin makes a slack junction slacker and F(T) larger still); dt/4
    where none applies.
    """
    binding = [k for k, v in limits.items() if math.isfinite(v) and v < dt]
    safety = {"myosin": 0.45 if integrator == "euler" else 0.9}
    candidates = [] if local is None else [local]
    for k in (["myosin"] if name == "myosin" else binding):
        candidates.append(safety.get(k, 0.9) * limits.get(k, math.inf))
    suggested = min(candidates) if candidates else math.inf
    if not (0 < suggested < dt):
        suggested = dt / 4.0
    return suggested, binding


def warn_local_dt(dt: float, limit: float, step: int) -> None:
    """Warn that ``dt`` was above the local vertex limit ζ l/T of a tense junction, which fell
    to ``limit`` during the run that ended at ``step``: no guard fires then, but the junction
    can be thrown back instead of collapsing (docs/STABILITY.md, "short junction under
    tension").  Points at the caller of ``Simulation.run``/``run_protocol``."""
    warnings.warn(StabilityWarning(
        f"dt = {dt:g} was above the stability limit ζ l/T of a short junction under tension "
        f"(down to {limit:.3g} t* in the run to step {step}): its ends can be thrown back "
        "instead of the junction collapsing, which changes the outcome with no guard firing; "
        f"dt <= {0.9 * limit:.2g} stays below it (docs/STABILITY.md)"), stacklevel=4)
