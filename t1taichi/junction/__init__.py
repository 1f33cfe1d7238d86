"""The single active junction (SPEC §1; paper eqs. 1–3, §S1.1, Fig. 1, Fig. S1, Table S1).

A junction of length ``l`` is a Maxwell element (stiffness k, rest length ``l0`` relaxing with
τ_v), an elastic barrier (stiffness B, rest length a) and an active element β (m − m0) in
parallel, with friction ζ against the surroundings and an external tension T_ext::

    ζ  dl/dt  = -T + T_ext
    τ_v dl0/dt = l - l0
    τ_m dm/dt  = 1 - m F(T)
    T    = k (l - l0) + B (l - a) + β (m - m0)
    F(T) = α + exp(-k0 (T - T*))

Units: length a, time t* = ζ/k, force k a.  No Taichi is needed here: the closed forms are numpy
expressions and the ODE is solved by :func:`scipy.integrate.solve_ivp` with a stiff-capable
method; a terminal event at ``l = 0`` marks the collapse of the junction (an active T1).

Closed forms (all broadcast over numpy arrays):

* :func:`m_eq` — steady myosin at mechanical equilibrium T = T_ext, 1/F(T_ext);
* :func:`contraction_force` — F_C = β (m_eq − m0) − T_ext, the largest barrier force B a a
  contracting junction overcomes (for B = 0, dl/dt = −F_C/ζ at the instant u = 0, m = m_eq;
  the sustained speed is |u_eq|/τ_v ≈ F_C/(k τ_v), see ``docs/JUNCTION.md``);
* :func:`critical_beta` — β_c = T_ext / (m_eq − m0), where F_C = 0;
* :func:`barrier_length` — l_eq = a − F_C/B, the length of the only fixed point for B > 0.

The reduced (u = l − l0, m) plane of Fig. S1C is covered by :func:`u_nullcline`,
:func:`m_nullcline`, :func:`reduced_rhs`, :func:`fixed_points` and :func:`classify`.  For B > 0
the tension also depends on l through B (l − a); the plane shown is the section l = l_eq, which
contains the fixed point GB = (u = 0, m = m_eq) (derivation in ``docs/JUNCTION.md``).

Modules: :mod:`~t1taichi.junction.closed_forms`, :mod:`~t1taichi.junction.ode` (the ODE and
:func:`simulate`), :mod:`~t1taichi.junction.batch` (:func:`simulate_batch`) and
:mod:`~t1taichi.junction.phase_plane` (the (u, m) plane); every public name is imported here.

Examples
--------
>>> from t1taichi.config import JunctionParams
>>> from t1taichi.junction import contraction_force, simulate
>>> p = JunctionParams()                       # T_ext = 0.5, beta = 2.5 (Fig. 1C)
>>> round(float(contraction_force(p.T_ext, p.beta, p)), 4)
0.2285
>>> r = simulate(p.replace(B=0.15), t_end=500.0)
>>> r.collapsed, round(r.t_collapse, 1)
(True, 108.6)
>>> r = simulate(p.replace(B=0.5), t_end=2000.0)
>>> r.collapsed, round(r.l_final, 4)
(False, 0.543)
"""

from t1taichi.junction.batch import BatchResult, simulate_batch
from t1taichi.junction.closed_forms import (
    F,
    barrier_length,
    contraction_force,
    critical_beta,
    m_eq,
    unbinding_rate,
)
from t1taichi.junction.ode import SOLVER_METHODS, JunctionResult, jacobian, rhs, simulate, tension
from t1taichi.junction.phase_plane import (
    FixedPoint,
    classify,
    fixed_points,
    m_nullcline,
    reduced_jacobian,
    reduced_rhs,
    u_nullcline,
)

__all__ = [
    "F",
    "unbinding_rate",
    "m_eq",
    "contraction_force",
    "critical_beta",
    "barrier_length",
    "tension",
    "rhs",
    "jacobian",
    "simulate",
    "simulate_batch",
    "JunctionResult",
    "BatchResult",
    "SOLVER_METHODS",
    "reduced_rhs",
    "reduced_jacobian",
    "u_nullcline",
    "m_nullcline",
    "fixed_points",
    "FixedPoint",
    "classify",
]
