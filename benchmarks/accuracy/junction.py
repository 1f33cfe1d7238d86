"""Case (a): the single active junction (SPEC §1, paper Fig. 1C) against a tight scipy solve.

The junction ODE has no Taichi engine, so the three integrators are transcribed here onto it
exactly as :func:`t1taichi.engine.physics.update_junction` and the step engines apply them to
a junction of the vertex model, in the reference code's order (SPEC §7): tension at the start
of the step; length ("the vertices") advanced with it; myosin with the step-start tension;
rest length with the new length (``heun`` then corrects all three).

* ``euler``: l += dt (T_ext − T)/ζ; m += dt/τ_m (1 − m F(T)); l0 += dt/τ_v (l_new − l0).
* ``exp``: l as Euler; m = m_∞ + (m − m_∞) e^{−F dt/τ_m} with m_∞ = 1/F(T) (exact for frozen
  T); l0 = l_new + (l0 − l_new) e^{−dt/τ_v} (exact for frozen l).
* ``heun``: the ``exp`` step as predictor (l*, m*, l0*), then the corrector: l by the
  trapezoid rule, l += dt/2 (v(l, l0, m) + v(l*, l0*, m*)); m and l0 by their exact steps again
  from the step start with F the mean of F(T) and F(T*), and l0 relaxing to the mean of the
  old and new lengths (the engine's ``physics.correct_junction``): second order in all three.

Reference: :func:`t1taichi.junction.simulate` (LSODA, rtol 1e-10, atol 1e-12, analytic
Jacobian, collapse as a root-found event).  Errors: the largest deviation of l, l0 and m from
the reference over the output times 0, 1, …, ``t_h`` t* (before the first collapse) and over
the barrier stiffnesses B of Fig. 1C, and the error of the collapse (T1) times.
"""

from __future__ import annotations

import math
import time

import numpy as np

from benchmarks.accuracy.common import INTEGRATORS, finite_or_none, fit_order, pairwise_orders

#: Barrier stiffnesses of Fig. 1C used here: three collapse (89.5, 95.7, 143.1 t*), one not.
B_VALUES = (0.0, 0.1, 0.2, 0.25)
#: Errors below this are the reference's own accuracy (rtol 1e-10 on O(1) states).
FLOOR = 1e-8
_EXP_CLIP = 700.0


def _params_arrays(params, B_values):
    names = ("k", "beta", "T_ext", "tau_v", "tau_m", "m0", "T_star", "k0", "alpha", "zeta",
             "a")
    c = {n: float(getattr(params, n)) for n in names}
    c["B"] = np.asarray(B_values, dtype=np.float64)
    return c


def integrate(params, B_values, integrator: str, dt: float, t_end: float,
              sample_dt: float = 1.0) -> dict:
    """Step a batch of junctions (one per B) with one of the engine's integrators.

    Parameters
    ----------
    params : JunctionParams
        Everything but B (and the initial state ``l_init, l0_init, m_init``).
    B_values : (n,) array_like
        Barrier stiffnesses (k).
    integrator : {"euler", "exp", "heun"}
    dt, t_end, sample_dt : float
        Step, horizon and output interval (t*); ``sample_dt`` must be a multiple of dt.

    Returns
    -------
    dict
        ``t`` (s,), ``l``, ``l0``, ``m`` (s, n) at the output times; ``t_collapse`` (n,)
        (NaN where l stays positive; linear interpolation between the steps around l = 0);
        ``wall_s`` the time of the loop; ``stable`` False if the state overflowed.
    """
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator = {integrator!r}: expected one of {INTEGRATORS}")
    c = _params_arrays(params, B_values)
    k, B, beta, T_ext = c["k"], c["B"], c["beta"], c["T_ext"]
    zeta, a, m0 = c["zeta"], c["a"], c["m0"]
    n = len(B)
    l = np.full(n, float(params.l_init))
    l0 = np.full(n, float(params.l0_init))
    m = np.full(n, float(params.m_init))
    per_sample = int(round(sample_dt / dt))
    n_steps = int(round(t_end / dt))
    decay_v = math.exp(-dt / c["tau_v"])
    t_c = np.full(n, np.nan)
    out_t, out_l, out_l0, out_m = [0.0], [l.copy()], [l0.copy()], [m.copy()]
    stable = True
    start = time.perf_counter()
    with np.errstate(over="ignore", invalid="ignore"):
        for step in range(n_steps):
            T = k * (l - l0) + B * (l - a) + beta * (m - m0)
            F = c["alpha"] + np.exp(np.minimum(-c["k0"] * (T - c["T_star"]), _EXP_CLIP))
            v = (T_ext - T) / zeta
            l_new = l + dt * v
            if integrator == "euler":
                m_new = m + (dt / c["tau_m"]) * (1.0 - m * F)
                l0_new = l0 + (dt / c["tau_v"]) * (l_new - l0)
            else:
                m_inf = 1.0 / F
                m_new = m_inf + (m - m_inf) * np.exp(-F * dt / c["tau_m"])
                l0_new = l_new + (l0 - l_new) * decay_v
            if integrator == "heun":  # corrector: trapezoid rule in every rate
                T_p = k * (l_new - l0_new) + B * (l_new - a) + beta * (m_new - m0)
                F_p = c["alpha"] + np.exp(np.minimum(-c["k0"] * (T_p - c["T_star"]),
                                                     _EXP_CLIP))
                l_new = l + 0.5 * dt * (v + (T_ext - T_p) / zeta)
                F_bar = 0.5 * (F + F_p)
                m_inf = 1.0 / F_bar
                m_new = m_inf + (m - m_inf) * np.exp(-F_bar * dt / c["tau_m"])
                l_bar = 0.5 * (l + l_new)
                l0_new = l_bar + (l0 - l_bar) * decay_v
            m, l0 = m_new, l0_new
            crossed = np.isnan(t_c) & (l > 0.0) & (l_new <= 0.0)
            if crossed.any():
                t_c[crossed] = (step + l[crossed] / (l[crossed] - l_new[crossed])) * dt
            l = l_new
            if (step + 1) % per_sample == 0:
                if not (np.all(np.isfinite(l)) and np.all(np.isfinite(m))
                        and np.all(np.abs(m) < 1e100)):
                    stable = False
                    break
                out_t.append((step + 1) * dt)
                out_l.append(l.copy())
                out_l0.append(l0.copy())
                out_m.append(m.copy())
    wall = time.perf_counter() - start
    return {"t": np.array(out_t), "l": np.array(out_l), "l0": np.array(out_l0),
            "m": np.array(out_m), "t_collapse": t_c, "wall_s": wall, "stable": stable}


def reference(params, B_values, t_h: float, t_end: float) -> dict:
    """The tight scipy solution: states at 0, 1, …, t_h and the collapse times."""
    from t1taichi.junction import simulate

    grid = np.arange(0.0, t_h + 0.5)
    ls, l0s, ms, tcs = [], [], [], []
    start = time.perf_counter()
    for b in B_values:
        r = simulate(params.replace(B=float(b)), t_end=t_end, t_eval=grid)
        if len(r.t) < len(grid) or not np.allclose(r.t[: len(grid)], grid):
            raise RuntimeError(f"B = {b}: the junction collapses at {r.t_collapse} t*, before "
                               f"the horizon t_h = {t_h}")
        ls.append(r.l[: len(grid)])
        l0s.append(r.l0[: len(grid)])
        ms.append(r.m[: len(grid)])
        tcs.append(r.t_collapse if r.collapsed else np.nan)
    return {"t": grid, "l": np.array(ls).T, "l0": np.array(l0s).T, "m": np.array(ms).T,
            "t_collapse": np.array(tcs, dtype=np.float64),
            "wall_s": time.perf_counter() - start}


def errors(run: dict, ref: dict) -> dict:
    """Max-norm errors of l, l0, m over the reference's output times and of collapse times."""
    n = len(ref["t"])
    if not run["stable"] or len(run["t"]) < n:
        return {"l": math.inf, "l0": math.inf, "m": math.inf, "state": math.inf,
                "t_collapse": math.inf}
    e = {name: float(np.max(np.abs(run[name][:n] - ref[name]))) for name in ("l", "l0", "m")}
    e["state"] = max(e.values())
    has = np.isfinite(ref["t_collapse"])
    dtc = np.abs(run["t_collapse"][has] - ref["t_collapse"][has])
    if not has.any():
        e["t_collapse"] = math.nan  # nothing collapses within the run
    else:
        e["t_collapse"] = float(np.max(dtc)) if np.all(np.isfinite(dtc)) else math.inf
    return e


def study(params=None, B_values=B_VALUES, dts=(0.32, 0.16, 0.08, 0.04, 0.02, 0.01, 0.005),
          t_h: float = 80.0, t_end: float = 150.0, integrators=INTEGRATORS,
          fit_max_dt: float = 0.005) -> dict:
    """Errors, wall times and fitted orders of every integrator over a ladder of dt.

    Parameters
    ----------
    params : JunctionParams, optional
        Default: Fig. 1C (T_ext = 0.5, β = 2.5, τ_v = τ_m = 10, α = 1).
    B_values : sequence of float
    dts : sequence of float
        Decreasing time steps; each must divide 1 t*.
    t_h : float
        Horizon of the trajectory errors (before the first collapse).
    t_end : float
        Run length (after the last collapse, for the collapse-time errors).
    integrators : sequence of str
    fit_max_dt : float
        Orders are fitted over the steps dt <= this (the asymptotic range: at larger dt the
        fast initial myosin transient is not resolved and local orders wander).

    Returns
    -------
    dict
        JSON-ready: ``rows`` (integrator, dt, errors, wall time), ``orders`` per integrator
        and error kind, the reference's cost and the set-up.
    """
    from t1taichi.config import JunctionParams

    params = params or JunctionParams()
    ref = reference(params, B_values, t_h, t_end)
    rows, orders = [], {}
    for integ in integrators:
        errs = []
        for dt in dts:
            run = integrate(params, B_values, integ, dt, t_end)
            e = errors(run, ref)
            errs.append(e)
            rows.append({"integrator": integ, "dt": dt, "wall_s": run["wall_s"],
                         "stable": run["stable"],
                         **{f"err_{k}": finite_or_none(v) for k, v in e.items()}})
        orders[integ] = {}
        fit = [i for i, dt in enumerate(dts) if dt <= fit_max_dt * (1 + 1e-12)]
        for kind in ("l", "l0", "m", "state", "t_collapse"):
            vals = [e[kind] for e in errs]
            orders[integ][kind] = fit_order([dts[i] for i in fit], [vals[i] for i in fit],
                                            FLOOR)
            orders[integ][f"{kind}_local"] = pairwise_orders(dts, vals)
    return {
        "case": "a",
        "title": "single junction (Fig. 1C) against scipy LSODA rtol 1e-10",
        "params": params.to_dict(),
        "B_values": list(B_values),
        "dts": list(dts),
        "fit_dts": [dt for dt in dts if dt <= fit_max_dt * (1 + 1e-12)],
        "t_h": t_h,
        "t_end": t_end,
        "reference": {"method": "LSODA", "rtol": 1e-10, "atol": 1e-12,
                      "wall_s": ref["wall_s"],
                      "t_collapse": [finite_or_none(x) for x in ref["t_collapse"]]},
        "floor": FLOOR,
        "rows": rows,
        "orders": orders,
        "timing_note": "wall time of the NumPy transcription (vectorised over the B values), "
                       "not of the Taichi engine",
    }
