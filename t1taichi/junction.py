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

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.sparse import bsr_matrix

from t1taichi.config import ConfigError, JunctionParams, check_keys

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

#: Stiff-capable ``solve_ivp`` methods accepted by :func:`simulate` and :func:`simulate_batch`.
#: LSODA (ODEPACK, automatic Adams/BDF switching) is the default: at rtol = 1e-10 it needs
#: ~20 ms per Fig. 1C junction against ~0.5 s for Radau, and its error test uses the max norm,
#: so a batch is controlled member by member.
SOLVER_METHODS = ("LSODA", "Radau", "BDF")

#: The exponent of F(T) is clipped here inside the ODE right-hand side only, so that a transient
#: with a hugely negative tension cannot overflow to inf (F would exceed e^700 ≈ 1e304 there,
#: i.e. m is already 0 to machine precision; the closed forms are not clipped).
_EXP_CLIP = 700.0


def _params(params: JunctionParams | None) -> JunctionParams:
    return JunctionParams() if params is None else params


# ---------------------------------------------------------------------------------------------
# Closed forms
# ---------------------------------------------------------------------------------------------

def unbinding_rate(T, params: JunctionParams | None = None):
    """Tension-dependent myosin unbinding rate F(T) = α + exp(−k0 (T − T*)) (paper eq. 3).

    Parameters
    ----------
    T : float or array_like
        Junction tension (k a).
    params : JunctionParams, optional
        Supplies ``alpha``, ``k0``, ``T_star``; default ``JunctionParams()``.

    Returns
    -------
    float or ndarray, same shape as ``T``
        F(T), in units of 1/τ_m (dimensionless).
    """
    p = _params(params)
    with np.errstate(over="ignore"):
        return p.alpha + np.exp(-p.k0 * (np.asarray(T, dtype=float) - p.T_star))


#: The paper's symbol for :func:`unbinding_rate`.
F = unbinding_rate


def m_eq(T_ext, params: JunctionParams | None = None):
    """Steady-state myosin at mechanical equilibrium, m_eq = 1/(α + exp(k0 (T* − T_ext))).

    Paper eq. (4); at equilibrium T = T_ext, so m_eq = 1/F(T_ext) (Fig. S1B is this curve).

    Parameters
    ----------
    T_ext : float or array_like
        External tension (k a).
    params : JunctionParams, optional
        Supplies ``alpha``, ``k0``, ``T_star``.

    Returns
    -------
    float or ndarray, same shape as ``T_ext``
        m_eq, dimensionless, in (0, 1/α).
    """
    return 1.0 / unbinding_rate(T_ext, params)


def contraction_force(T_ext, beta, params: JunctionParams | None = None):
    """Contraction force F_C = β (m_eq(T_ext) − m0) − T_ext (paper Fig. 1B).

    F_C > 0: the junction contracts and overcomes any barrier with B a < F_C; F_C < 0: it
    extends.

    Parameters
    ----------
    T_ext, beta : float or array_like
        External tension and activity (k a); broadcast together.
    params : JunctionParams, optional
        Supplies ``alpha``, ``k0``, ``T_star``, ``m0``.

    Returns
    -------
    float or ndarray, broadcast shape of ``T_ext`` and ``beta``
        F_C (k a).
    """
    p = _params(params)
    T_ext = np.asarray(T_ext, dtype=float)
    return np.asarray(beta, dtype=float) * (m_eq(T_ext, p) - p.m0) - T_ext


def critical_beta(T_ext, params: JunctionParams | None = None):
    """Critical activity β_c = T_ext / (m_eq − m0), the β at which F_C = 0 (paper eq. 5).

    Where m_eq > m0, F_C grows with β and the junction is contractile exactly for β > β_c
    (β_c < 0 for T_ext < 0: every β ≥ 0 contracts).  Where m_eq ≤ m0 (T_ext ≤ T* for α = 1)
    myosin sits at or below its reference level, activity does not pull the junction in, and no
    finite β gives a threshold of that form: the result is ``+inf``.  NaN inputs give NaN.

    Parameters
    ----------
    T_ext : float or array_like
        External tension (k a).
    params : JunctionParams, optional
        Supplies ``alpha``, ``k0``, ``T_star``, ``m0``.

    Returns
    -------
    float or ndarray, same shape as ``T_ext``
        β_c (k a), ``+inf`` where m_eq ≤ m0.
    """
    p = _params(params)
    T_ext = np.asarray(T_ext, dtype=float)
    excess = m_eq(T_ext, p) - p.m0
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(excess > 0.0, T_ext / np.where(excess > 0.0, excess, 1.0), np.inf)
    out = np.where(np.isnan(T_ext), np.nan, out)
    return out[()] if out.ndim == 0 else out


def barrier_length(params: JunctionParams | None = None) -> float | None:
    """Equilibrium length with an elastic barrier, l_eq = a − F_C/B (paper, Fig. 1C).

    For B > 0 the full system has exactly one fixed point, (l, l0, m) = (l_eq, l_eq, m_eq),
    where u = l − l0 = 0 and T = T_ext.  If l_eq ≤ 0 (B a ≤ F_C) it cannot be reached: the
    junction collapses to l = 0 first.  For B = 0 there is no fixed length (the junction drifts
    at constant speed, see :func:`fixed_points`) and ``None`` is returned.

    Parameters
    ----------
    params : JunctionParams, optional
        Uses ``B``, ``a``, ``T_ext``, ``beta`` and the myosin parameters.

    Returns
    -------
    float or None
        l_eq (a); may be negative (then the junction collapses); ``None`` for B = 0.
    """
    p = _params(params)
    if p.B == 0.0:
        return None
    return float(p.a - contraction_force(p.T_ext, p.beta, p) / p.B)


# ---------------------------------------------------------------------------------------------
# The ODE
# ---------------------------------------------------------------------------------------------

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
    p = _params(params)
    return p.k * (l - l0) + p.B * (l - p.a) + p.beta * (m - p.m0)


def _vec(params_list) -> dict[str, np.ndarray]:
    """Stack the fields the right-hand side uses into arrays of shape (n,)."""
    names = ("k", "B", "beta", "T_ext", "tau_v", "tau_m", "m0", "T_star", "k0", "alpha",
             "zeta", "a")
    return {n: np.array([getattr(p, n) for p in params_list], dtype=float) for n in names}


def _rhs_arrays(l, l0, m, c):
    """Right-hand side and its 3×3 Jacobian blocks for arrays of junctions.

    ``l, l0, m`` are (n,) arrays and ``c`` the output of :func:`_vec`.  Returns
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
    d, _ = _rhs_arrays(y[0:1], y[1:2], y[2:3], _vec([_params(params)]))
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
    _, J = _rhs_arrays(y[0:1], y[1:2], y[2:3], _vec([_params(params)]))
    return J[0]


def _check_solver(t_end, method, rtol, atol):
    if isinstance(t_end, bool) or not isinstance(t_end, (int, float)) or not (
            math.isfinite(t_end) and t_end > 0):
        raise ConfigError(f"t_end = {t_end!r} is out of range: expected a finite number > 0")
    if method not in SOLVER_METHODS:
        raise ConfigError(f"method = {method!r} is not accepted: expected one of "
                          f"{', '.join(repr(s) for s in SOLVER_METHODS)}")
    for name, value in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"{name} = {value!r} is out of range: expected a number > 0")


def _check_t_eval(t_eval, t_end):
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
    p = _params(params)
    _check_solver(t_end, method, rtol, atol)
    t_eval = _check_t_eval(t_eval, t_end)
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


# ---------------------------------------------------------------------------------------------
# Batch
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BatchResult:
    """Trajectories of a batch of junctions, from :func:`simulate_batch`.

    ``S`` is the broadcast shape of the varied parameter arrays.

    Attributes
    ----------
    params : ndarray of JunctionParams, shape S
        Parameters of each member.
    t : (n_t,) float64 ndarray
        Output times (t*), common to all members.
    l, l0, m : S + (n_t,) float64 ndarray
        Length (a), rest length (a), myosin; NaN after a member's collapse.
    collapsed : S bool ndarray
        Whether each member reached l = 0.
    t_collapse : S float64 ndarray
        Collapse time (t*), NaN where there was none.
    l_final, l0_final, m_final : S float64 ndarray
        State at the collapse, or at ``t_end`` (l_final = 0 at a collapse).
    t_end : float
        Requested end time (t*).
    """

    params: np.ndarray
    t: np.ndarray
    l: np.ndarray
    l0: np.ndarray
    m: np.ndarray
    collapsed: np.ndarray
    t_collapse: np.ndarray
    l_final: np.ndarray
    l0_final: np.ndarray
    m_final: np.ndarray
    t_end: float

    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape S."""
        return self.collapsed.shape


def simulate_batch(params: JunctionParams | None, vary: Mapping[str, object],
                   t_end: float = 1000.0, *, t_eval=None, method: str = "LSODA",
                   rtol: float = 1e-10, atol: float = 1e-12) -> BatchResult:
    """Integrate many junctions at once, as one vectorised ODE system.

    The 3 n states are interleaved per junction, ``(l_0, l0_0, m_0, l_1, ...)``, so that the
    Jacobian is block diagonal: banded (width 2) for LSODA, a sparse block matrix for Radau and
    BDF.  The members share the solver's steps, and LSODA's max-norm error test keeps each
    member within the tolerances, so results agree with :func:`simulate` to about the
    tolerance.  Collapse times are the first downward zero of each member's l on the dense
    output (refined with Brent's method); integration ends when every member has collapsed or at
    ``t_end``.  A member keeps being integrated after its collapse (the equations are smooth
    through l = 0), but its outputs after ``t_collapse`` are masked with NaN.

    Parameters
    ----------
    params : JunctionParams or None
        Base parameters (default ``JunctionParams()``).
    vary : mapping of field name to array_like
        Fields of :class:`JunctionParams` to vary, e.g. ``{"B": [0, 0.05, 0.1]}``; the arrays
        are broadcast together to the batch shape S.  Every member is validated as a
        ``JunctionParams`` (a bad value raises :class:`ConfigError` naming the field).
    t_end : float
        Final time (t*).
    t_eval : (n_t,) array_like, optional
        Common output times in [0, t_end]; default 201 equally spaced times.
    method : {"LSODA", "Radau", "BDF"}
    rtol, atol : float
        Tolerances of ``solve_ivp``.

    Returns
    -------
    BatchResult

    Examples
    --------
    >>> import numpy as np
    >>> from t1taichi.junction import simulate_batch
    >>> r = simulate_batch(None, {"B": np.array([0.0, 0.1, 0.25])}, t_end=400.0)
    >>> r.collapsed.tolist()
    [True, True, False]
    """
    base = _params(params)
    _check_solver(t_end, method, rtol, atol)
    t_eval = _check_t_eval(t_eval, t_end)
    if t_eval is None:
        t_eval = np.linspace(0.0, float(t_end), 201)
    vary = dict(vary)
    check_keys(vary, [f.name for f in dataclasses.fields(JunctionParams)], "simulate_batch vary")
    arrays = []
    for key, value in vary.items():
        try:
            arrays.append(np.asarray(value, dtype=float))
        except (TypeError, ValueError):
            raise ConfigError(f"vary[{key!r}] = {value!r} has the wrong type: expected an "
                              "array of numbers") from None
    try:
        arrays = np.broadcast_arrays(*arrays) if arrays else [np.zeros(())]
    except ValueError:
        raise ConfigError("the arrays in vary do not broadcast together: shapes "
                          f"{', '.join(str(a.shape) for a in arrays)}") from None
    shape = arrays[0].shape
    if arrays[0].size == 0:
        raise ConfigError("vary gives an empty batch")
    flat = [a.ravel() for a in arrays]
    n = int(np.prod(shape, dtype=int))
    members = np.empty(n, dtype=object)
    for i in range(n):
        members[i] = base.replace(**{k: float(a[i]) for k, a in zip(vary, flat, strict=True)}) \
            if vary else base
    c = _vec(members)
    y0 = np.stack([[p.l_init for p in members], [p.l0_init for p in members],
                   [p.m_init for p in members]], axis=1).ravel()

    def fun(t, y):
        d, _ = _rhs_arrays(y[0::3], y[1::3], y[2::3], c)
        return np.stack(d, axis=1).ravel()

    # Jacobian: block diagonal with 3×3 blocks.
    if method == "LSODA":
        extra = {"lband": 2, "uband": 2}

        def jac(t, y):
            J = _rhs_arrays(y[0::3], y[1::3], y[2::3], c)[1]
            packed = np.zeros((5, 3 * n))
            for r in range(3):
                for s in range(3):
                    # jac_packed[uband + i - j, j] = jac[i, j], i = 3b + r, j = 3b + s
                    packed[2 + r - s, s::3] = J[:, r, s]
            return packed
    else:
        extra = {}
        indptr = np.arange(n + 1)

        def jac(t, y):
            J = _rhs_arrays(y[0::3], y[1::3], y[2::3], c)[1]
            return bsr_matrix((J, indptr[:-1], indptr), shape=(3 * n, 3 * n)).tocsc()

    def all_collapsed(t, y):
        return np.max(y[0::3])

    all_collapsed.terminal = True
    all_collapsed.direction = -1
    t_c = np.where(y0[0::3] == 0.0, 0.0, np.nan)      # l_init = 0: collapsed at t = 0
    Y = np.full((n, 3, t_eval.size), np.nan)
    final = y0.reshape(n, 3).copy()
    if np.isnan(t_c).any():
        sol = solve_ivp(fun, (0.0, float(t_end)), y0, method=method, jac=jac, dense_output=True,
                        events=all_collapsed, rtol=rtol, atol=atol, **extra)
        if sol.status < 0:
            raise RuntimeError(f"junction batch ODE solver failed: {sol.message}")
        l_steps = sol.y[0::3]                                  # (n, n_steps)
        for i in np.flatnonzero(np.isnan(t_c)):
            below = np.flatnonzero(l_steps[i] <= 0.0)
            if below.size == 0:
                continue
            j = below[0]
            if l_steps[i, j] == 0.0:
                t_c[i] = sol.t[j]
            else:
                t_c[i] = brentq(lambda s, i=i: sol.sol(s)[3 * i], sol.t[j - 1], sol.t[j],
                                xtol=1e-14, rtol=4 * np.finfo(float).eps)
        if sol.status == 1:          # the last member reached l = 0 within the root tolerance
            t_c[np.isnan(t_c)] = sol.t_events[0][0]
        inside = t_eval <= sol.t[-1]
        if inside.any():
            Y[:, :, inside] = sol.sol(t_eval[inside]).reshape(n, 3, -1)
        final = sol.y[:, -1].reshape(n, 3).copy()
        for i in np.flatnonzero(t_c > 0):
            final[i] = sol.sol(t_c[i])[3 * i:3 * i + 3]
    collapsed = ~np.isnan(t_c)
    final[collapsed, 0] = 0.0
    after = collapsed[:, None] & (t_eval[None, :] > np.where(collapsed, t_c, np.inf)[:, None])
    Y[np.broadcast_to(after[:, None, :], Y.shape)] = np.nan
    return BatchResult(
        params=members.reshape(shape), t=t_eval,
        l=Y[:, 0].reshape(shape + (-1,)), l0=Y[:, 1].reshape(shape + (-1,)),
        m=Y[:, 2].reshape(shape + (-1,)), collapsed=collapsed.reshape(shape),
        t_collapse=t_c.reshape(shape), l_final=final[:, 0].reshape(shape),
        l0_final=final[:, 1].reshape(shape), m_final=final[:, 2].reshape(shape),
        t_end=float(t_end))


# ---------------------------------------------------------------------------------------------
# The (u, m) plane: nullclines, fixed points, stability
# ---------------------------------------------------------------------------------------------

def _barrier_offset(params: JunctionParams, l) -> float:
    """B (l − a) in the section of fixed ``l`` (default l = l_eq, where it equals −F_C)."""
    if params.B == 0.0:
        return 0.0
    if l is None:
        return -float(contraction_force(params.T_ext, params.beta, params))
    return params.B * (float(l) - params.a)


def reduced_rhs(u, m, params: JunctionParams | None = None, l: float | None = None):
    """Right-hand side of the reduced system in the (u = l − l0, m) plane.

    ζ du/dt = −(ζ/τ_v) u − T + T_ext,  τ_m dm/dt = 1 − m F(T),  T = k u + B (l − a) + β (m − m0).

    For B = 0 this is closed and exact.  For B > 0 it is the flow within the section of fixed
    ``l`` (default l = l_eq, the section through GB; see :func:`fixed_points`).

    Parameters
    ----------
    u, m : float or array_like
        Maxwell extension (a) and myosin; broadcast together.
    params : JunctionParams, optional
    l : float, optional
        Length of the section (a), used only for B > 0; default :func:`barrier_length`.

    Returns
    -------
    (du/dt, dm/dt) : tuple of float or ndarray
        In a/t* and 1/t*.
    """
    p = _params(params)
    u = np.asarray(u, dtype=float)
    m = np.asarray(m, dtype=float)
    T = p.k * u + _barrier_offset(p, l) + p.beta * (m - p.m0)
    du = -u / p.tau_v + (p.T_ext - T) / p.zeta
    dm = (1.0 - m * unbinding_rate(T, p)) / p.tau_m
    return du, dm


def reduced_jacobian(u: float, m: float, params: JunctionParams | None = None,
                     l: float | None = None) -> np.ndarray:
    """Jacobian of :func:`reduced_rhs` with respect to (u, m).

    Returns
    -------
    (2, 2) ndarray
        ``[[du'/du, du'/dm], [dm'/du, dm'/dm]]`` in 1/t*.
    """
    p = _params(params)
    T = p.k * u + _barrier_offset(p, l) + p.beta * (m - p.m0)
    e = math.exp(-p.k0 * (T - p.T_star))
    dF = -p.k0 * e
    Fv = p.alpha + e
    return np.array([[-1.0 / p.tau_v - p.k / p.zeta, -p.beta / p.zeta],
                     [-m * dF * p.k / p.tau_m, -(Fv + m * dF * p.beta) / p.tau_m]])


def _tension_on_m_nullcline(m, p: JunctionParams):
    """T with m F(T) = 1, i.e. T = T* − ln(1/m − α)/k0; NaN outside 0 < m < 1/α."""
    m = np.asarray(m, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = 1.0 / m - p.alpha
        return np.where((m > 0) & (x > 0), p.T_star - np.log(np.where(x > 0, x, 1.0)) / p.k0,
                        np.nan)


def u_nullcline(m, params: JunctionParams | None = None, l: float | None = None):
    """The u-nullcline du/dt = 0 as u(m): u = (T_ext − B (l − a) − β (m − m0)) / (k + ζ/τ_v).

    Parameters
    ----------
    m : float or array_like
        Myosin values.
    params : JunctionParams, optional
    l : float, optional
        Section length for B > 0 (default l_eq, where −B (l − a) = F_C).

    Returns
    -------
    float or ndarray, same shape as ``m``
        u (a).
    """
    p = _params(params)
    m = np.asarray(m, dtype=float)
    return (p.T_ext - _barrier_offset(p, l) - p.beta * (m - p.m0)) / (p.k + p.zeta / p.tau_v)


def m_nullcline(m, params: JunctionParams | None = None, l: float | None = None):
    """The m-nullcline dm/dt = 0 as u(m): u = (T(m) − B (l − a) − β (m − m0)) / k.

    T(m) = T* − ln(1/m − α)/k0 solves m F(T) = 1; it exists for 0 < m < 1/α (NaN elsewhere).

    Parameters
    ----------
    m : float or array_like
        Myosin values.
    params : JunctionParams, optional
    l : float, optional
        Section length for B > 0 (default l_eq).

    Returns
    -------
    float or ndarray, same shape as ``m``
        u (a), NaN where m ∉ (0, 1/α).
    """
    p = _params(params)
    m = np.asarray(m, dtype=float)
    return (_tension_on_m_nullcline(m, p) - _barrier_offset(p, l) - p.beta * (m - p.m0)) / p.k


def classify(eigenvalues, tol: float = 1e-12) -> str:
    """Name a fixed point from its Jacobian eigenvalues.

    Parameters
    ----------
    eigenvalues : (n,) array_like of complex
    tol : float
        Relative tolerance (to the largest |λ|) for "zero" real and imaginary parts.

    Returns
    -------
    str
        ``"stable node"``, ``"stable focus"``, ``"unstable node"``, ``"unstable focus"``,
        ``"saddle"``, ``"saddle-focus"`` or ``"non-hyperbolic"``.
    """
    ev = np.asarray(eigenvalues, dtype=complex)
    scale = max(float(np.max(np.abs(ev))), np.finfo(float).tiny)
    re, im = ev.real / scale, ev.imag / scale
    if np.any(np.abs(re) <= tol):
        return "non-hyperbolic"
    spiral = bool(np.any(np.abs(im) > tol))
    if np.all(re < 0):
        return "stable focus" if spiral else "stable node"
    if np.all(re > 0):
        return "unstable focus" if spiral else "unstable node"
    return "saddle-focus" if spiral else "saddle"


@dataclass(frozen=True)
class FixedPoint:
    """A fixed point in the (u, m) plane (paper Fig. S1C).

    Attributes
    ----------
    name : str
        ``"G0"`` (B = 0; ``"G0_1"``, ``"G0_2"``, … if there are several) or ``"GB"`` (B > 0).
    u : float
        Maxwell extension u_eq (a).
    m : float
        Myosin m_eq.
    T : float
        Tension at the fixed point (k a).
    l : float or None
        Length l_eq (a) for GB (negative: unreachable, the junction collapses first); ``None``
        for G0, where l drifts.
    dl_dt : float
        Length drift at the fixed point (a/t*): u_eq/τ_v for G0, 0 for GB.
    eigenvalues : ndarray of complex
        Jacobian eigenvalues (1/t*): of the reduced 2-D system for G0, of the full 3-D
        (l, l0, m) system for GB.
    kind : str
        :func:`classify` of ``eigenvalues``.
    """

    name: str
    u: float
    m: float
    T: float
    l: float | None
    dl_dt: float
    eigenvalues: np.ndarray
    kind: str

    @property
    def stable(self) -> bool:
        """All eigenvalues have negative real parts."""
        return bool(np.all(np.real(self.eigenvalues) < 0))


def fixed_points(params: JunctionParams | None = None, n_scan: int = 4001) -> list[FixedPoint]:
    """Fixed points of the junction in the (u, m) plane, with their stability.

    **B = 0** (G0).  T does not depend on l, so (u, m) is a closed 2-D system.  On the
    u-nullcline T = T_ext − (ζ/τ_v) u; on the m-nullcline m = 1/F(T); with u = (T − β (m − m0))/k
    the fixed points are the roots T of

        g(T) = T − T_ext + (ζ/(k τ_v)) (T − β (1/F(T) − m0)),

    all of which lie in [T_lo, T_hi] with T_lo = (T_ext − ε β m0)/(1 + ε),
    T_hi = (T_ext + ε β (1/α − m0))/(1 + ε), ε = ζ/(k τ_v), because 0 < 1/F < 1/α.  They are
    found by a sign scan of ``n_scan`` points and Brent's method; u_eq = τ_v (T_ext − T)/ζ and
    l drifts at dl/dt = u_eq/τ_v (< 0: steady contraction).

    **B > 0** (GB).  The full system has the single fixed point u = 0, T = T_ext, m = m_eq,
    l = l0 = l_eq; its stability is that of the 3-D (l, l0, m) Jacobian.

    Parameters
    ----------
    params : JunctionParams, optional
    n_scan : int
        Scan points for bracketing the roots of g (B = 0); pairs of roots closer than
        (T_hi − T_lo)/n_scan can be missed.

    Returns
    -------
    list of FixedPoint
        Sorted by u.
    """
    p = _params(params)
    if p.B > 0.0:
        me = float(m_eq(p.T_ext, p))
        leq = barrier_length(p)
        ev = np.linalg.eigvals(jacobian([leq, leq, me], p))
        return [FixedPoint("GB", 0.0, me, float(p.T_ext), leq, 0.0, ev, classify(ev))]

    eps = p.zeta / (p.k * p.tau_v)

    def g(T):
        return T - p.T_ext + eps * (T - p.beta * (m_eq(T, p) - p.m0))

    lo = (p.T_ext - eps * p.beta * p.m0) / (1 + eps)
    hi = (p.T_ext + eps * p.beta * (1.0 / p.alpha - p.m0)) / (1 + eps)
    pad = 1e-9 * max(1.0, abs(lo), abs(hi))
    grid = np.linspace(lo - pad, hi + pad, n_scan)
    gv = g(grid)
    roots = list(grid[gv == 0.0])
    for j in np.flatnonzero(np.sign(gv[:-1]) * np.sign(gv[1:]) < 0):
        roots.append(brentq(g, grid[j], grid[j + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps))
    out = []
    for T in sorted(roots):
        u = p.tau_v * (p.T_ext - T) / p.zeta
        m = float(m_eq(T, p))
        ev = np.linalg.eigvals(reduced_jacobian(u, m, p))
        out.append(FixedPoint("G0", float(u), m, float(T), None, float(u / p.tau_v), ev,
                              classify(ev)))
    out.sort(key=lambda fp: fp.u)
    if len(out) > 1:
        out = [dataclasses.replace(fp, name=f"G0_{i + 1}") for i, fp in enumerate(out)]
    return out
