"""Closed forms of the single-junction model: F(T), m_eq, F_C, β_c and l_eq (paper eqs. 3–5).

All broadcast over numpy arrays; ``params`` defaults to ``JunctionParams()`` everywhere.
"""

from __future__ import annotations

import numpy as np

from t1taichi.config import JunctionParams

__all__ = ["F", "unbinding_rate", "m_eq", "contraction_force", "critical_beta",
           "barrier_length", "params_or_default"]


def params_or_default(params: JunctionParams | None) -> JunctionParams:
    """``params``, or ``JunctionParams()`` for ``None``."""
    return JunctionParams() if params is None else params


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
    p = params_or_default(params)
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
    p = params_or_default(params)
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
    p = params_or_default(params)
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
    p = params_or_default(params)
    if p.B == 0.0:
        return None
    return float(p.a - contraction_force(p.T_ext, p.beta, p) / p.B)
