"""A straightforward vectorised NumPy implementation of the same model and step.

Two uses: an independent evaluation that the Taichi kernels are tested against (forces,
tensions, energy, whole steps), and the baseline of the performance benchmark
(:mod:`benchmarks.step`).  It follows SPEC §2 literally with scatter-adds
(``np.bincount``) instead of the device's gather, so it shares no code with the kernels
except the noise generator's numpy twin.
"""

from __future__ import annotations

import numpy as np

from t1taichi.config import ModelParams
from t1taichi.engine.rng import normal_pair_np
from t1taichi.frame import side_moments

__all__ = ["Geometry", "geometry", "tensions", "forces", "energy", "NumpyStepper"]


class Geometry:
    """Per-cell and per-junction geometry of a state (plain arrays)."""

    def __init__(self, area, perim, length, lvec, mact):
        self.area, self.perim, self.length, self.lvec, self.mact = (area, perim, length, lvec,
                                                                    mact)


def geometry(x, he_origin, he_face, myosin, n_cells) -> Geometry:
    """Cell areas (a²), perimeters (a), m_act, junction lengths and vectors (h = 2e)."""
    a = x[he_origin[0::2]]
    b = x[he_origin[1::2]]
    lvec = b - a
    length = np.hypot(lvec[:, 0], lvec[:, 1])
    inner = he_face >= 0
    f = he_face[inner]
    (area,) = side_moments(x, f, he_origin[inner], he_origin[np.flatnonzero(inner) ^ 1],
                           n_cells, order=0)
    perim = np.bincount(f, np.repeat(length, 2)[inner], minlength=n_cells)
    mact = np.bincount(f, myosin[inner], minlength=n_cells)
    return Geometry(area, perim, length, lvec, mact)


def _side(values, faces):
    """values[faces] with 0 where faces == -1."""
    out = np.zeros(faces.shape)
    ok = faces >= 0
    out[ok] = values[faces[ok]]
    return out


def active_tension(he_face, myosin, beta, params: ModelParams):
    """Active tension per junction (SPEC §2, both conventions)."""
    c0, c1 = he_face[0::2], he_face[1::2]
    b0, b1 = _side(beta, c0), _side(beta, c1)
    m0, m1 = myosin[0::2], myosin[1::2]
    t = b0 * (m0 - params.m0) + b1 * (m1 - params.m0)
    if params.convention == "reference":
        t = np.where((b0 > 0) & (b1 > 0), 0.5 * t, 0.0)
    return t


def spring_constant(params: ModelParams) -> float:
    """k_e: 2k in the reference convention, k in the paper's."""
    return 2.0 * params.k if params.convention == "reference" else params.k


def tensions(geo: Geometry, he_face, l0, myosin, cp, params: ModelParams, active=True):
    """T_e = Σ_sides Γ(P − P0) + k_e (l − l0) + active term, (E,)."""
    c0, c1 = he_face[0::2], he_face[1::2]
    tp = cp["gamma"] * (geo.perim - cp["P0"])
    T = _side(tp, c0) + _side(tp, c1) + spring_constant(params) * (geo.length - l0)
    if active:
        T = T + active_tension(he_face, myosin, cp["beta"], params)
    return T


def forces(n, geo: Geometry, he_origin, he_face, T, cp, f_ext=None):
    """Forces on the n vertices by scatter-add over half-edges, (n, 2)."""
    p = cp["kappa"] * (geo.area - cp["A0"])
    pL = _side(p, he_face)
    pR = _side(p, he_face[np.arange(len(he_face)) ^ 1])
    lv = np.repeat(geo.lvec, 2, axis=0)
    lv[1::2] *= -1.0  # half-edge 2e+1 points the other way
    Th = np.repeat(T / geo.length, 2)
    fx = 0.5 * (pL - pR) * (-lv[:, 1]) + Th * lv[:, 0]
    fy = 0.5 * (pL - pR) * lv[:, 0] + Th * lv[:, 1]
    F = np.stack([np.bincount(he_origin, fx, minlength=n),
                  np.bincount(he_origin, fy, minlength=n)], axis=1)
    if f_ext is not None:
        F = F + f_ext
    return F


def energy(tissue, cp, params: ModelParams, active=True) -> float:
    """E = Σ_C [κ/2 δA² + Γ/2 δP²] + Σ_e [k_e/2 (l − l0)² + T_act l] (f* a)."""
    geo = geometry(tissue.x, tissue.he_origin, tissue.he_face, tissue.myosin,
                   tissue.n_cells)
    e = 0.5 * cp["kappa"] * (geo.area - cp["A0"]) ** 2 + 0.5 * cp["gamma"] * (
        geo.perim - cp["P0"]) ** 2
    total = float(np.sum(e))
    total += float(np.sum(0.5 * spring_constant(params) * (geo.length - tissue.l0) ** 2))
    if active:
        total += float(np.sum(active_tension(tissue.he_face, tissue.myosin, cp["beta"],
                                             params) * geo.length))
    return total


class NumpyStepper:
    """The forward Euler / Euler–Maruyama step of SPEC §7 in vectorised NumPy.

    Parameters
    ----------
    tissue : Tissue
        Mesh (its arrays are copied); topology stays fixed (no T1 pass).
    cp : dict of (C,) arrays
        Per-cell ``kappa``, ``gamma``, ``A0``, ``P0``, ``beta``.
    params : ModelParams
    dt : float
    seed : int
    active, visco : bool
        Phase-2 switches (activity, viscoelastic rest length).
    """

    def __init__(self, tissue, cp, params: ModelParams, dt: float, seed: int = 0,
                 active: bool = True, visco: bool = True, step: int = 0):
        self.x = tissue.x.copy()
        self.l0 = tissue.l0.copy()
        self.myo = tissue.myosin.copy()
        self.org = tissue.he_origin.copy()
        self.face = tissue.he_face.copy()
        self.n_cells = tissue.n_cells
        self.cp, self.p, self.dt, self.seed = cp, params, float(dt), int(seed)
        self.active, self.visco, self.step_index = active, visco, int(step)
        self.z = np.bincount(self.face[self.face >= 0], minlength=self.n_cells)
        self.f_ext = np.zeros_like(self.x)
        self.f_ext[:, 0] = tissue.vertex_pull * params.f_pull
        c0, c1 = self.face[0::2], self.face[1::2]
        self._lo, self._hi = np.minimum(c0, c1), np.maximum(c0, c1)
        self._swap = c0 > c1
        self.T = None

    def step(self, n: int = 1) -> None:
        """Advance n steps."""
        p, dt = self.p, self.dt
        inner = self.face >= 0
        for _ in range(n):
            geo = geometry(self.x, self.org, self.face, self.myo, self.n_cells)
            T = tensions(geo, self.face, self.l0, self.myo, self.cp, p, self.active)
            F = forces(len(self.x), geo, self.org, self.face, T, self.cp, self.f_ext)
            self.x = self.x + (dt / p.zeta) * F
            Th = np.repeat(T, 2)
            Fu = p.alpha + np.exp(-p.k0 * (Th - p.T_star))
            rate = np.zeros_like(self.myo)
            f = self.face[inner]
            rate[inner] = (p.M - geo.mact[f]) - self.z[f] * self.myo[inner] * Fu[inner]
            new = self.myo + (dt / p.tau_m) * rate
            if p.noise > 0:
                a, b = normal_pair_np(self.seed, self.step_index, self._lo, self._hi)
                n0 = np.where(self._swap, b, a)
                n1 = np.where(self._swap, a, b)
                noise = np.empty_like(self.myo)
                noise[0::2], noise[1::2] = n0, n1
                new = new + np.sqrt(p.noise * dt) / p.tau_m * noise
            self.myo = np.where(inner, new, self.myo)
            if self.visco:
                lv = self.x[self.org[1::2]] - self.x[self.org[0::2]]
                self.l0 = self.l0 + (dt / p.tau_v) * (np.hypot(lv[:, 0], lv[:, 1]) - self.l0)
            self.T = T
            self.step_index += 1
