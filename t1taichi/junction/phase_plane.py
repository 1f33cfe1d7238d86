"""The reduced (u = l − l0, m) plane of paper Fig. S1C: nullclines, fixed points, stability.

For B > 0 the tension also depends on l through B (l − a); the plane is then the section of
fixed ``l`` (default l = l_eq, through the fixed point GB; derivation in ``docs/JUNCTION.md``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from t1taichi.config import JunctionParams
from t1taichi.junction.closed_forms import (
    barrier_length,
    contraction_force,
    m_eq,
    params_or_default,
    unbinding_rate,
)
from t1taichi.junction.ode import jacobian

__all__ = ["reduced_rhs", "reduced_jacobian", "u_nullcline", "m_nullcline", "fixed_points",
           "FixedPoint", "classify"]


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
    p = params_or_default(params)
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
    p = params_or_default(params)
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
    p = params_or_default(params)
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
    p = params_or_default(params)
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
    p = params_or_default(params)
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
