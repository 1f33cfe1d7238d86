"""The junction ODE (paper eq. 1) and its solve for one junction, :func:`simulate`.

:func:`rhs_arrays` evaluates the right-hand side and its Jacobian for arrays of junctions; the
batch solver (:mod:`t1taichi.junction.batch`) uses it, while :func:`simulate` has its own
scalar closures (a second, independent implementation the batch tests compare against).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from t1taichi.config import ConfigError, JunctionParams
from t1taichi.junction.closed_forms import params_or_default

__all__ = ["SOLVER_METHODS", "tension", "rhs", "jacobian", "simulate", "JunctionResult",
           "stack_params", "rhs_arrays", "check_solver", "check_t_eval"]

#: Stiff-capable ``solve_ivp`` methods accepted by :func:`simulate` and :func:`simulate_batch`.
#: LSODA (ODEPACK, automatic Adams/BDF switching) is the default: at rtol = 1e-10 it needs
#: ~20 ms per Fig. 1C junction against ~0.5 s for Radau, and its error test uses the max norm,
#: so a batch is controlled member by member.
SOLVER_METHODS = ("LSODA", "Radau", "BDF")

#: The exponent of F(T) is clipped here inside the ODE right-hand side only, so that a transient
#: with a hugely negative tension cannot overflow to inf (F would exceed e^700 ≈ 1e304 there,
#: i.e. m is already 0 to machine precision; the closed forms are not clipped).
_EXP_CLIP = 700.0


def tension(l, l0, m, params: JunctionParams | None = None):
    """Junction tension T = k (l − l0) + B (l − a) + β (m − m0) (paper §S1.1).

    Parameters
    ----------
    l, l0 : float or array_like
        Length and rest length (a).
    m : float or array_like
        Bound myosin (dimensionless).
    params : JunctionParams, optional

    Returns
    -------
    float or ndarray, broadcast shape
        T (k a).
    """
    p = params_or_default(params)
    return p.k * (l - l0) + p.B * (l - p.a) + p.beta * (m - p.m0)


def stack_params(params_list) -> dict[str, np.ndarray]:
    """Stack the fields the right-hand side uses into arrays of shape (n,)."""
    names = ("k", "B", "beta", "T_ext", "tau_v", "tau_m", "m0", "T_star", "k0", "alpha",
             "zeta", "a")
    return {n: np.array([getattr(p, n) for p in params_list], dtype=float) for n in names}


def rhs_arrays(l, l0, m, c):
    """Right-hand side and its 3×3 Jacobian blocks for arrays of junctions.

    ``l, l0, m`` are (n,) arrays and ``c`` the output of :func:`stack_params`.  Returns
    ``(dl, dl0, dm)`` of shape (n,) each and ``J`` of shape (n, 3, 3) with
    ``J[i, r, s] = d(rhs_r)/d(y_s)`` for junction i, state order (l, l0, m).
    """
    T = c["k"] * (l - l0) + c["B"] * (l - c["a"]) + c["beta"] * (m - c["m0"])
    e = np.exp(np.minimum(-c["k0"] * (T - c["T_star"]), _EXP_CLIP))
    Fv = c["alpha"] + e
    dl = (c["T_ext"] - T) / c["zeta"]
    dl0 = (l - l0) / c["tau_v"]
    dm = (1.0 - m * Fv) / c["tau_m"]
    dT = np.stack([c["k"] + c["B"], -c["k"], c["beta"]], axis=-1)      # dT/d(l, l0, m)
    dF_dT = -c["k0"] * e
    J = np.empty(l.shape + (3, 3))
    J[:, 0, :] = -dT / c["zeta"][:, None]
    J[:, 1, 0] = 1.0 / c["tau_v"]
    J[:, 1, 1] = -1.0 / c["tau_v"]
    J[:, 1, 2] = 0.0
    J[:, 2, :] = -(m * dF_dT)[:, None] * dT / c["tau_m"][:, None]
    J[:, 2, 2] -= Fv / c["tau_m"]
    return (dl, dl0, dm), J


def rhs(t: float, y, params: JunctionParams | None = None) -> np.ndarray:
    """Right-hand side of the junction ODE (paper eq. 1), state ``y = (l, l0, m)``.

    Parameters
    ----------
    t : float
        Time (t*); the system is autonomous, ``t`` is unused.
    y : (3,) array_like
        ``(l, l0, m)``: length (a), rest length (a), myosin.
    params : JunctionParams, optional

    Returns
    -------
    (3,) ndarray
        ``(dl/dt, dl0/dt, dm/dt)`` in a/t*, a/t*, 1/t*.
    """
    y = np.asarray(y, dtype=float)
    d, _ = rhs_arrays(y[0:1], y[1:2], y[2:3], stack_params([params_or_default(params)]))
    return np.concatenate(d)


def jacobian(y, params: JunctionParams | None = None) -> np.ndarray:
    """Jacobian of :func:`rhs`, ``J[r, s] = d(dy_r/dt)/dy_s`` with state order (l, l0, m).

    Parameters
    ----------
    y : (3,) array_like
        ``(l, l0, m)``.
    params : JunctionParams, optional

    Returns
    -------
    (3, 3) ndarray
        In 1/t*.
    """
    y = np.asarray(y, dtype=float)
    _, J = rhs_arrays(y[0:1], y[1:2], y[2:3], stack_params([params_or_default(params)]))
    return J[0]


def check_solver(t_end, method, rtol, atol) -> None:
    """Refuse an end time, method or tolerance that ``solve_ivp`` should not be given.

    Raises
    ------
    ConfigError
        Naming the bad argument and what is expected.
    """
    if isinstance(t_end, bool) or not isinstance(t_end, (int, float)) or not (
            math.isfinite(t_end) and t_end > 0):
        raise ConfigError(f"t_end = {t_end!r} is out of range: expected a finite number > 0")
    if method not in SOLVER_METHODS:
        raise ConfigError(f"method = {method!r} is not accepted: expected one of "
                          f"{', '.join(repr(s) for s in SOLVER_METHODS)}")
    for name, value in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"{name} = {value!r} is out of range: expected a number > 0")


def check_t_eval(t_eval, t_end):
    """``t_eval`` as a float array (``None`` stays ``None``), checked against ``t_end``.

    Raises
    ------
    ConfigError
        Not 1-D, not finite, not strictly increasing, or outside [0, t_end].
    """
    if t_eval is None:
        return None
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or not np.all(np.isfinite(t_eval)) or np.any(np.diff(t_eval) <= 0) \
            or (t_eval.size and (t_eval[0] < 0 or t_eval[-1] > t_end)):
        raise ConfigError("t_eval must be a 1-D, strictly increasing array of times in "
                          f"[0, t_end = {t_end!r}]")
    return t_eval


@dataclass(frozen=True)
class JunctionResult:
    """Trajectory of one junction, from :func:`simulate`.

    Attributes
    ----------
    params : JunctionParams
        The parameters that ran.
    t : (n,) float64 ndarray
        Output times (t*), increasing; the last one is ``t_collapse`` if the junction collapsed.
    l, l0, m : (n,) float64 ndarray
        Length (a), rest length (a), myosin at ``t``.
    collapsed : bool
        Whether l reached 0 (an active T1) before ``t_end``.
    t_collapse : float or None
        Time of the collapse (t*), ``None`` if none.
    t_end : float
        Requested end time (t*).
    """

    params: JunctionParams
    t: np.ndarray
    l: np.ndarray
    l0: np.ndarray
    m: np.ndarray
    collapsed: bool
    t_collapse: float | None
    t_end: float

    @property
    def u(self) -> np.ndarray:
        """Maxwell extension u = l − l0, shape (n,), units a."""
        return self.l - self.l0

    @property
    def T(self) -> np.ndarray:
        """Tension T(t), shape (n,), units k a."""
        return tension(self.l, self.l0, self.m, self.params)

    @property
    def l_final(self) -> float:
        """Length at the end of the run (0 at a collapse), a."""
        return float(self.l[-1])

    @property
    def l0_final(self) -> float:
        """Rest length at the end of the run, a."""
        return float(self.l0[-1])

    @property
    def m_final(self) -> float:
        """Myosin at the end of the run."""
        return float(self.m[-1])


def simulate(params: JunctionParams | None = None, t_end: float = 1000.0, *, t_eval=None,
             method: str = "LSODA", rtol: float = 1e-10, atol: float = 1e-12
             ) -> JunctionResult:
    """Integrate one junction from ``(l_init, l0_init, m_init)`` until collapse or ``t_end``.

    Parameters
    ----------
    params : JunctionParams, optional
        Model parameters and initial state; default ``JunctionParams()``.
    t_end : float
        Final time (t*), finite and > 0.
    t_eval : (n,) array_like, optional
        Output times in [0, t_end], strictly increasing; default: the solver's own steps.
        When the junction collapses, the output stops at the collapse time, which is appended.
    method : {"LSODA", "Radau", "BDF"}
        Stiff-capable ``solve_ivp`` method (analytic Jacobian supplied).
    rtol, atol : float
        Tolerances of ``solve_ivp``.

    Returns
    -------
    JunctionResult

    Raises
    ------
    ConfigError
        Bad ``t_end``, ``method``, tolerances or ``t_eval``.
    RuntimeError
        The solver failed (not expected for valid parameters).

    Notes
    -----
    The collapse is a terminal ``solve_ivp`` event on l crossing 0 downwards, located by root
    finding on the dense output.  A junction started at ``l_init = 0`` is collapsed at t = 0.
    """
    p = params_or_default(params)
    check_solver(t_end, method, rtol, atol)
    t_eval = check_t_eval(t_eval, t_end)
    y0 = np.array([p.l_init, p.l0_init, p.m_init])
    if p.l_init == 0.0:
        one = np.array([0.0])
        return JunctionResult(p, one, one.copy(), np.array([p.l0_init]), np.array([p.m_init]),
                              True, 0.0, float(t_end))
    k, B, beta, T_ext = p.k, p.B, p.beta, p.T_ext
    tau_v, tau_m, m0, T_star, k0, alpha, zeta, a = (p.tau_v, p.tau_m, p.m0, p.T_star, p.k0,
                                                    p.alpha, p.zeta, p.a)
    exp = math.exp

    # Scalar closures: ~4× faster than the array kernel for one junction (a second,
    # independent implementation of the equations that the batch tests compare against).
    def fun(t, y):
        l, l0, m = y
        T = k * (l - l0) + B * (l - a) + beta * (m - m0)
        return np.array([(T_ext - T) / zeta, (l - l0) / tau_v,
                         (1.0 - m * (alpha + exp(min(-k0 * (T - T_star), _EXP_CLIP)))) / tau_m])

    def jac(t, y):
        l, l0, m = y
        T = k * (l - l0) + B * (l - a) + beta * (m - m0)
        e = exp(min(-k0 * (T - T_star), _EXP_CLIP))
        q = m * k0 * e / tau_m                    # -m dF/dT / tau_m
        return np.array([[-(k + B) / zeta, k / zeta, -beta / zeta],
                         [1.0 / tau_v, -1.0 / tau_v, 0.0],
                         [q * (k + B), -q * k, q * beta - (alpha + e) / tau_m]])

    def collapse(t, y):
        return y[0]

    collapse.terminal = True
    collapse.direction = -1
    sol = solve_ivp(fun, (0.0, float(t_end)), y0, method=method, jac=jac, t_eval=t_eval,
                    events=collapse, rtol=rtol, atol=atol)
    if sol.status < 0:
        raise RuntimeError(f"junction ODE solver failed: {sol.message}")
    t, y = sol.t, sol.y
    collapsed = sol.status == 1
    t_c = None
    if collapsed:
        t_c = float(sol.t_events[0][0])
        y_c = sol.y_events[0][0].copy()
        y_c[0] = 0.0                         # the event root: l = 0 up to the root tolerance
        keep = t < t_c
        t = np.append(t[keep], t_c)
        y = np.concatenate([y[:, keep], y_c[:, None]], axis=1)
    return JunctionResult(p, t, y[0].copy(), y[1].copy(), y[2].copy(), collapsed, t_c,
                          float(t_end))
