"""Linear stability limits of the time step (docs/STABILITY.md).

Each subsystem of one step (SPEC §7) is an explicit update whose linearisation about the
current state has an amplification factor per mode; the step is stable while every factor
stays within [−1, 1].  This module evaluates, with NumPy on a host copy of the state, the
largest dt for which that holds:

* vertices (forward Euler, and the Heun predictor–corrector, whose real-axis stability
  interval is the same): ``dt < 2 ζ / λ_max``, λ_max the largest eigenvalue of the Hessian
  of E_total (l0 and myosin frozen) with respect to the vertex positions, found by Lanczos
  iteration on finite-difference Hessian–vector products of :func:`reference.forces`;
* myosin, per cell C (z_C half-edges, F_e = F(T_e)): Euler needs
  ``dt < 2 τ_m / λ_max(𝟙𝟙ᵀ + z_C diag F_e)``; the exponential update is stable unless the
  pool coupling overshoots (a bisection on dt of the exact per-cell amplification matrix);
* rest lengths: Euler ``dt < 2 τ_v`` (the coupling to the vertices can only relax it),
  the exponential update is unconditionally stable.

The myosin limits ignore the feedback of myosin on tension through the active term, which
lowers the decay rate (positive feedback) and so can only relax the numerical limit.

Examples
--------
>>> from t1taichi import ModelParams, RunOptions, Simulation
>>> from t1taichi.mesh import hexagonal_patch
>>> sim = Simulation(hexagonal_patch(7, 7), ModelParams(noise=0.0, f_pull=0.0),
...                  options=RunOptions(arch="cpu"))
>>> lim = sim.dt_limits()
>>> round(lim["vertex"], 3), round(lim["myosin"], 2)
(0.146, 3.93)
"""

from __future__ import annotations

import math

import numpy as np

from t1taichi.config import ModelParams
from t1taichi.engine import reference

__all__ = ["vertex_lambda_max", "myosin_dt_limit", "dt_limits"]

#: Largest tissue (vertices) whose vertex limit is computed (Lanczos on the host).
MAX_LANCZOS_VERTICES = 10_000


def vertex_lambda_max(tissue, cp: dict, params: ModelParams, active: bool,
                      h: float = 1e-6) -> float:
    """Largest eigenvalue of the Hessian of E_total in the vertex positions (f*/a).

    Parameters
    ----------
    tissue : Tissue
        The state (positions, topology, l0 and myosin, both frozen).
    cp : dict of (C,) arrays
        Per-cell ``kappa``, ``gamma``, ``A0``, ``P0``, ``beta``.
    params : ModelParams
    active : bool
        Whether the active tension is on (phase 2).
    h : float
        Finite-difference step (units of a) of the Hessian–vector products.
    """
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigsh

    x0 = tissue.x.astype(np.float64).ravel()
    n = x0.size
    org, face, myo = tissue.he_origin, tissue.he_face, tissue.myosin

    def force(x):
        x = x.reshape(-1, 2)
        geo = reference.geometry(x, org, face, myo, tissue.n_cells)
        T = reference.tensions(geo, face, tissue.l0, myo, cp, params, active=active)
        return reference.forces(len(x), geo, org, face, T, cp).ravel()

    def hv(v):
        v = np.asarray(v, np.float64).ravel()
        nv = np.linalg.norm(v)
        if nv == 0:
            return np.zeros_like(v)
        eps = h / nv
        return -(force(x0 + eps * v) - force(x0 - eps * v)) / (2 * eps)

    if n <= 400:  # small: the dense Hessian is cheaper and exact
        H = np.column_stack([hv(e) for e in np.eye(n)])
        return float(np.linalg.eigvalsh(0.5 * (H + H.T))[-1])
    op = LinearOperator((n, n), matvec=hv, dtype=np.float64)
    try:
        val = eigsh(op, k=1, which="LA", tol=1e-5, maxiter=2000,
                    v0=np.random.default_rng(0).standard_normal(n),
                    return_eigenvectors=False)
        return float(val[0])
    except ArpackNoConvergence as err:
        return float(err.eigenvalues.max()) if len(err.eigenvalues) else math.nan


def _cell_rows(tissue, values_h):
    """Per-cell (C, maxs) array of a per-half-edge quantity and the side counts."""
    ns = tissue.cell_nsides()
    rows = tissue.cell_hedges(int(ns.max()))
    out = np.where(rows >= 0, values_h[np.maximum(rows, 0)], np.nan)
    return out, ns


def myosin_dt_limit(tissue, tension, params: ModelParams, integrator: str = "euler") -> float:
    """Largest stable dt (t*) of the myosin update at the given tensions.

    Parameters
    ----------
    tissue : Tissue
        Topology (side counts z_C, which half-edges belong to which cell).
    tension : (E,) float
        Junction tensions (f*).
    params : ModelParams
    integrator : {"euler", "exp", "heun"}
        "euler": forward Euler; "exp" and "heun": the exact Ornstein–Uhlenbeck step with
        frozen tension and pool.
    """
    expo = -params.k0 * (np.repeat(np.asarray(tension, np.float64), 2) - params.T_star)
    F_h = params.alpha + np.exp(np.minimum(expo, 700.0))
    F, ns = _cell_rows(tissue, F_h)
    tau = params.tau_m
    if integrator == "euler":
        lam = 0.0
        for z in np.unique(ns):
            Fz = F[ns == z, :z]
            A = np.ones((len(Fz), z, z)) + z * np.einsum("ci,ij->cij", Fz, np.eye(z))
            lam = max(lam, float(np.linalg.eigvalsh(A)[:, -1].max()))
        return 2.0 * tau / lam if lam > 0 else math.inf

    def stable(dt):
        # m'_e = d_e m_e + w_e (M − m_act + m_e), w_e = (1 − d_e)/λ_e: the Jacobian
        # diag(d_e) − w 𝟙ᵀ + diag(w_e) is similar to diag(d + w) − √w √wᵀ (symmetric)
        for z in np.unique(ns):
            lam_e = 1.0 + z * F[ns == z, :z]
            d = np.exp(-lam_e * dt / tau) if math.isfinite(dt) else np.zeros_like(lam_e)
            w = (1.0 - d) / lam_e
            sw = np.sqrt(w)
            J = np.einsum("ci,ij->cij", d + w, np.eye(z)) - sw[:, :, None] * sw[:, None, :]
            if np.linalg.eigvalsh(J)[:, 0].min() <= -1.0:
                return False
        return True

    if stable(math.inf):
        return math.inf
    lo, hi = 0.0, tau
    for _ in range(60):
        if not stable(hi):
            break
        lo, hi = hi, 2 * hi
    else:
        return math.inf
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def dt_limits(tissue, cp: dict, params: ModelParams, tension, *, active: bool, visco: bool,
              integrator: str = "euler") -> dict:
    """The linear stability limits of dt at a state, per subsystem (t*).

    Forward Euler (and the other integrators' explicit parts) is stable while dt stays below
    each of them (docs/STABILITY.md):

    * ``vertex``: 2ζ/λ_max, λ_max the largest eigenvalue of the Hessian of the energy (l0 and
      myosin frozen) in the vertex positions; NaN for a tissue larger than
      ``MAX_LANCZOS_VERTICES``;
    * ``myosin``: Euler 2τ_m/max_C λ_max(𝟙𝟙ᵀ + z_C diag F(T_e)) over the cells; the
      exponential update's own (much weaker) limit with ``integrator="exp"``/``"heun"``;
    * ``rest_length``: 2τ_v for Euler in phase 2, otherwise inf.

    Returns
    -------
    dict of str to float
        ``inf`` where a subsystem sets no limit.
    """
    out = {}
    if tissue.n_vertices <= MAX_LANCZOS_VERTICES:
        lam = vertex_lambda_max(tissue, cp, params, active)
        out["vertex"] = 2.0 * params.zeta / lam if lam > 0 else math.inf
    else:
        out["vertex"] = math.nan
    out["myosin"] = myosin_dt_limit(tissue, tension, params, integrator)
    out["rest_length"] = 2.0 * params.tau_v if (visco and integrator == "euler") else math.inf
    return out
