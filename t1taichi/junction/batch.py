"""Many junctions in one vectorised ODE system: :func:`simulate_batch` and its result."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.sparse import bsr_matrix

from t1taichi.config import ConfigError, JunctionParams, check_keys
from t1taichi.junction.closed_forms import params_or_default
from t1taichi.junction.ode import check_solver, check_t_eval, rhs_arrays, stack_params

__all__ = ["BatchResult", "simulate_batch"]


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
    base = params_or_default(params)
    check_solver(t_end, method, rtol, atol)
    t_eval = check_t_eval(t_eval, t_end)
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
    c = stack_params(members)
    y0 = np.stack([[p.l_init for p in members], [p.l0_init for p in members],
                   [p.m_init for p in members]], axis=1).ravel()

    def fun(t, y):
        d, _ = rhs_arrays(y[0::3], y[1::3], y[2::3], c)
        return np.stack(d, axis=1).ravel()

    # Jacobian: block diagonal with 3×3 blocks.
    if method == "LSODA":
        extra = {"lband": 2, "uband": 2}

        def jac(t, y):
            J = rhs_arrays(y[0::3], y[1::3], y[2::3], c)[1]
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
            J = rhs_arrays(y[0::3], y[1::3], y[2::3], c)[1]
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
