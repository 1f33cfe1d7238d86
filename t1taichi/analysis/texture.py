"""Graner et al. (2008) texture tensors of a cellular pattern (paper §S1.3, eqs. S13–S21).

Per frame
    M = ⟨ℓ⊗ℓ⟩ over the region's links (texture, a²); U = ½ (log M − log M_ref) (statistical
    strain; M_ref is the texture of the first frame, the undeformed patch).

Per interval between consecutive frames k and k+1 (Δt = t_{k+1} − t_k), with the links present
in both frames ("conserved", N_c of them), ℓ̄ = ½ (ℓ_k + ℓ_{k+1}) and Δℓ = ℓ_{k+1} − ℓ_k
    M_c = (1/N_c) Σ ℓ̄⊗ℓ̄,   C = (1/N_c) Σ ℓ̄⊗Δℓ / Δt   ((a⊗b)_ij = a_i b_j),   B = C + Cᵀ,
    G = Cᵀ M_c⁻¹ (the velocity gradient that fits the links best),
    V = ½ (M_c⁻¹ C + Cᵀ M_c⁻¹) = sym G,   Ω = ½ (Cᵀ M_c⁻¹ − M_c⁻¹ C) = antisym G;
with the links that appeared (present at k+1 only) and disappeared (present at k only),
N_tot = ½ (N_k + N_{k+1}) and M_mid = ½ (M_k + M_{k+1})
    T = (Σ_appeared ℓ⊗ℓ − Σ_disappeared ℓ⊗ℓ) / (N_tot Δt),
    P = −¼ (M_mid⁻¹ T + T M_mid⁻¹).

Sign and factor of P are derived in ``docs/ANALYSIS.md`` so that V ≈ DU/Dt + P, with the
Jaumann (corotational) derivative DU/Dt = dU/dt − Ω U + U Ω; the printed eq. (S17),
+½ (M⁻¹T + T M⁻¹), has the wrong sign and twice the magnitude.  Because the time-centred link
ℓ̄ is used in both C and M_c, an affine map x → F x between two frames gives exactly
G = (2/Δt)(F − I)(F + I)⁻¹ for any lattice and any topology changes elsewhere: a rigid
rotation gives V = 0 exactly and F = exp(L Δt) gives G = L + O(|L|³ Δt²).

Total strain ε_tot(t) = ∫_{t_pull}^{t} V dt' is a *per-interval sum* Σ V_k Δt_k (V_k is the
interval's own rate, so this is the exact integral of the piecewise-constant rate; the interval
that contains t_pull counts with the fraction after it), and likewise ∫P, ∫DU/Dt.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from t1taichi.analysis.links import LinkSet

__all__ = [
    "IntervalTensors",
    "TextureSeries",
    "expm_sym",
    "interval_tensors",
    "logm_spd",
    "principal_axes",
    "texture",
    "texture_series",
]

_EYE = np.eye(2)


# ---------------------------------------------------------------------------------------------
# 2×2 symmetric matrix functions in closed form


def _sym_parts(S):
    S = np.asarray(S, dtype=np.float64)
    a, c = S[..., 0, 0], S[..., 1, 1]
    b = 0.5 * (S[..., 0, 1] + S[..., 1, 0])
    m = 0.5 * (a + c)
    r = np.hypot(0.5 * (a - c), b)
    dev = np.empty(S.shape)
    dev[..., 0, 0] = 0.5 * (a - c)
    dev[..., 1, 1] = -0.5 * (a - c)
    dev[..., 0, 1] = dev[..., 1, 0] = b
    return m, r, dev


def logm_spd(M) -> np.ndarray:
    """Matrix logarithm of symmetric positive-definite 2×2 matrices, in closed form.

    With eigenvalues m ± r (m the mean, r ≥ 0), log M = ½ log(m² − r²) I
    + (atanh(r/m)/r) (M − m I); the coefficient tends to 1/m as r → 0 (series used there).

    Parameters
    ----------
    M : (..., 2, 2) float64
        Symmetric positive-definite matrices (the symmetric part is used).

    Returns
    -------
    (..., 2, 2) float64

    Raises
    ------
    ValueError
        If a matrix is not positive definite (or not finite).

    Examples
    --------
    >>> np.allclose(logm_spd(np.diag([np.e, 1.0])), np.diag([1.0, 0.0]))
    True
    """
    m, r, dev = _sym_parts(M)
    if not np.all(np.isfinite(m) & np.isfinite(r) & (m - r > 0)):
        raise ValueError("logm_spd: matrix is not symmetric positive definite")
    x = r / m
    small = x < 1e-4
    with np.errstate(divide="ignore", invalid="ignore"):
        coef = np.where(small, (1.0 + x * x / 3.0) / m, np.arctanh(np.where(small, 0.0, x)) / r)
    iso = 0.5 * np.log((m - r) * (m + r))
    return iso[..., None, None] * _EYE + coef[..., None, None] * dev


def expm_sym(S) -> np.ndarray:
    """Matrix exponential of symmetric 2×2 matrices, in closed form.

    exp S = e^m [cosh r I + (sinh r / r)(S − m I)] with eigenvalues m ± r.

    Parameters
    ----------
    S : (..., 2, 2) float64
        Symmetric matrices (the symmetric part is used).

    Returns
    -------
    (..., 2, 2) float64
        Symmetric positive-definite; ``expm_sym(logm_spd(M)) == M`` to rounding.
    """
    m, r, dev = _sym_parts(S)
    small = r < 1e-4
    with np.errstate(divide="ignore", invalid="ignore"):
        sinhc = np.where(small, 1.0 + r * r / 6.0, np.sinh(r) / np.where(small, 1.0, r))
    e = np.exp(m)
    return (e * np.cosh(r))[..., None, None] * _EYE + (e * sinhc)[..., None, None] * dev


def _inv2(M):
    M = np.asarray(M, dtype=np.float64)
    det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
    out = np.empty(M.shape)
    out[..., 0, 0] = M[..., 1, 1]
    out[..., 1, 1] = M[..., 0, 0]
    out[..., 0, 1] = -M[..., 0, 1]
    out[..., 1, 0] = -M[..., 1, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return out / det[..., None, None]


def _T(A):
    return np.swapaxes(A, -1, -2)


def principal_axes(S):
    """Eigenvalues and orientations of symmetric 2×2 tensors, largest eigenvalue first.

    Parameters
    ----------
    S : (..., 2, 2) float64

    Returns
    -------
    values : (..., 2) float64
        (λ_max, λ_min).
    angles : (..., 2) float64
        Orientation of each eigenvector, radians in [0, π) from the x axis.
    """
    m, r, dev = _sym_parts(S)
    values = np.stack([m + r, m - r], axis=-1)
    theta = 0.5 * np.arctan2(dev[..., 0, 1], dev[..., 0, 0])   # axis of the larger eigenvalue
    theta = np.mod(theta, np.pi)
    theta = np.where(theta > np.pi - 1e-12, 0.0, theta)         # rounding below 0 is still 0
    angles = np.stack([theta, np.mod(theta + 0.5 * np.pi, np.pi)], axis=-1)
    return values, angles


# ---------------------------------------------------------------------------------------------
# Frame and interval tensors


def texture(vectors) -> np.ndarray:
    """Texture M = ⟨ℓ⊗ℓ⟩ of a set of link vectors (eq. S13).

    Parameters
    ----------
    vectors : (n_links, 2) float64
        Link vectors, units of a.

    Returns
    -------
    (2, 2) float64
        Units of a²; NaN when there are no links.
    """
    v = np.asarray(vectors, dtype=np.float64).reshape(-1, 2)
    if not len(v):
        return np.full((2, 2), np.nan)
    return v.T @ v / len(v)


@dataclass(frozen=True)
class IntervalTensors:
    """Tensors of one interval between two frames (see the module docstring).

    Attributes
    ----------
    t0, t1 : float
        Times of the two frames, t*.
    M0, M1 : (2, 2) float64
        Textures of the two frames, a².
    M_conserved : (2, 2) float64
        M_c over the conserved links at mid-interval, a².
    C, B : (2, 2) float64
        Geometric texture change over conserved links, a²/t*.
    T : (2, 2) float64
        Topological texture change, a²/t*.
    G : (2, 2) float64
        Fitted velocity gradient Cᵀ M_c⁻¹, 1/t*.
    V, spin, P : (2, 2) float64
        Velocity gradient (sym G), spin Ω (antisym G) and plastic rate, 1/t*.
    dilution : float
        ½ Δ(log N)/Δt, 1/t*: the isotropic rate at which a change in the number of links
        (links joining or leaving the region at its border) shifts U (``docs/ANALYSIS.md``).
    n0, n1, n_conserved, n_appeared, n_disappeared : int
        Link counts.
    appeared, disappeared : (k, 2) int64
        Cell pairs of the appeared / disappeared links.
    """

    t0: float
    t1: float
    M0: np.ndarray
    M1: np.ndarray
    M_conserved: np.ndarray
    C: np.ndarray
    B: np.ndarray
    T: np.ndarray
    G: np.ndarray
    V: np.ndarray
    spin: np.ndarray
    P: np.ndarray
    dilution: float
    n0: int
    n1: int
    n_conserved: int
    n_appeared: int
    n_disappeared: int
    appeared: np.ndarray
    disappeared: np.ndarray

    @property
    def dt(self) -> float:
        """Length of the interval, t*."""
        return self.t1 - self.t0


def _plastic(M_mid, T):
    Mi = _inv2(M_mid)
    return -0.25 * (Mi @ T + T @ Mi)


def interval_tensors(links0: LinkSet, links1: LinkSet) -> IntervalTensors:
    """C, B, T, V, Ω and P between two frames' links.

    Parameters
    ----------
    links0, links1 : LinkSet
        The links of the earlier and of the later frame (same region, same tissue).

    Returns
    -------
    IntervalTensors

    Raises
    ------
    ValueError
        If the later frame is not later.
    """
    dt = links1.t - links0.t
    if not dt > 0:
        raise ValueError(f"frames must be in increasing time order (t = {links0.t:g}, then "
                         f"{links1.t:g})")
    _, i0, i1 = np.intersect1d(links0.keys, links1.keys, assume_unique=True,
                               return_indices=True)
    l0, l1 = links0.vectors[i0], links1.vectors[i1]
    lbar, dl = 0.5 * (l0 + l1), l1 - l0
    nc = len(i0)
    if nc:
        Mc = lbar.T @ lbar / nc
        C = lbar.T @ dl / (nc * dt)
    else:
        Mc = C = np.full((2, 2), np.nan)
    G = C.T @ _inv2(Mc)
    V = 0.5 * (G + G.T)
    spin = 0.5 * (G - G.T)
    gone = np.ones(len(links0), bool)
    gone[i0] = False
    new = np.ones(len(links1), bool)
    new[i1] = False
    la, ld = links1.vectors[new], links0.vectors[gone]
    n0, n1 = len(links0), len(links1)
    n_tot = 0.5 * (n0 + n1)
    T = (la.T @ la - ld.T @ ld) / (n_tot * dt)
    M0, M1 = texture(links0.vectors), texture(links1.vectors)
    P = _plastic(0.5 * (M0 + M1), T)
    dilution = 0.5 * np.log(n1 / n0) / dt if n0 and n1 else np.nan
    return IntervalTensors(
        t0=links0.t, t1=links1.t, M0=M0, M1=M1, M_conserved=Mc, C=C, B=C + C.T, T=T, G=G,
        V=V, spin=spin, P=P, dilution=float(dilution), n0=n0, n1=n1, n_conserved=nc,
        n_appeared=int(new.sum()), n_disappeared=int(gone.sum()),
        appeared=links1.pairs[new], disappeared=links0.pairs[gone])


# ---------------------------------------------------------------------------------------------
# Time series


def _cumulative_from(t, rates, t_from):
    """∫_{t_from}^{t_i} of a piecewise-constant rate (rates[k] on [t_k, t_{k+1}]) at each t_i.

    Parameters
    ----------
    t : (n,) float64
    rates : (n − 1, ...) float64
    t_from : float

    Returns
    -------
    (n, ...) float64
    """
    dt = np.diff(t)
    inc = rates * dt.reshape((-1,) + (1,) * (rates.ndim - 1))
    cum = np.concatenate([np.zeros((1,) + rates.shape[1:]), np.cumsum(inc, axis=0)])
    if t_from <= t[0] or len(t) < 2:
        base = cum[0]
    elif t_from >= t[-1]:
        base = cum[-1]
    else:
        k = int(np.searchsorted(t, t_from, side="right")) - 1
        base = cum[k] + rates[k] * (t_from - t[k])
    return cum - base


@dataclass(frozen=True)
class TextureSeries:
    """Texture tensors of a trajectory, per frame and per interval.

    Attributes
    ----------
    t : (n,) float64
        Frame times, t*.
    t_from : float
        Where the integrals start (the activation time t_pull), t*.
    n_links : (n,) int64
        Links of the region in each frame.
    M : (n, 2, 2) float64
        Texture, a².
    M_ref : (2, 2) float64
        Reference texture of U (the first frame's unless given), a².
    U : (n, 2, 2) float64
        Statistical strain ½ (log M − log M_ref), dimensionless.
    C, B, T, V, spin, P : (n − 1, 2, 2) float64
        Interval tensors (rates, 1/t* for V, Ω, P; a²/t* for C, B, T).
    dilution : (n − 1,) float64
        ½ Δ(log N)/Δt per interval, 1/t*.
    n_appeared, n_disappeared : (n − 1,) int64
        Links that appeared / disappeared in each interval.
    eps_tot : (n, 2, 2) float64
        ∫_{t_from}^{t} V dt' (per-interval sum).
    int_P : (n, 2, 2) float64
        ∫_{t_from}^{t} P dt'.
    int_DU : (n, 2, 2) float64
        ∫_{t_from}^{t} DU/Dt dt' (Jaumann), i.e. U(t) − U(t_from) corrected for rotation.
    int_dilution : (n,) float64
        ∫_{t_from}^{t} ½ d(log N)/dt' dt' = ½ log(N(t)/N(t_from)).
    """

    t: np.ndarray
    t_from: float
    n_links: np.ndarray
    M: np.ndarray
    M_ref: np.ndarray
    U: np.ndarray
    C: np.ndarray
    B: np.ndarray
    T: np.ndarray
    V: np.ndarray
    spin: np.ndarray
    P: np.ndarray
    dilution: np.ndarray
    n_appeared: np.ndarray
    n_disappeared: np.ndarray
    eps_tot: np.ndarray
    int_P: np.ndarray
    int_DU: np.ndarray
    int_dilution: np.ndarray

    @property
    def t_mid(self) -> np.ndarray:
        """Mid-times of the intervals, (n − 1,) float64, t*."""
        return 0.5 * (self.t[1:] + self.t[:-1])

    @property
    def eps_xx_minus_yy(self) -> np.ndarray:
        """Convergence–extension measure ε_xx − ε_yy of ε_tot, (n,) (< 0: CE against x)."""
        return self.eps_tot[:, 0, 0] - self.eps_tot[:, 1, 1]

    def balance_residual(self, dilution: bool = True) -> np.ndarray:
        """∫V − ∫DU/Dt − ∫P (− ∫ dilution·I), (n, 2, 2): what V ≈ DU/Dt + P leaves over.

        Parameters
        ----------
        dilution : bool
            Also subtract the isotropic term from the change in the number of links (only
            non-zero when links join or leave the region; it does not affect ε_xx − ε_yy).
        """
        res = self.eps_tot - self.int_DU - self.int_P
        if dilution:
            res = res - self.int_dilution[:, None, None] * _EYE
        return res

    def window_mean(self, values, t_center: float, half_width: float) -> float | None:
        """Time average of a per-frame quantity over [t_center − w, t_center + w].

        The quantity is interpolated linearly between frames (exact for the integrals, which
        are piecewise linear); None when the window is not inside the recorded times.

        Parameters
        ----------
        values : (n,) float64
            A per-frame quantity, e.g. :attr:`eps_xx_minus_yy`.
        t_center, half_width : float
            t*.
        """
        lo, hi = t_center - half_width, t_center + half_width
        if lo < self.t[0] - 1e-9 or hi > self.t[-1] + 1e-9:
            return None
        grid = np.linspace(lo, hi, 201)
        return float(np.mean(np.interp(grid, self.t, np.asarray(values, dtype=np.float64))))


class TextureAccumulator:
    """Builds a :class:`TextureSeries` from link sets fed one frame at a time.

    Only the previous frame's links are kept, so a long trajectory is analysed in one pass
    with memory proportional to its number of frames, not links × frames.
    """

    def __init__(self):
        self._prev: LinkSet | None = None
        self._t, self._n, self._M = [], [], []
        self._iv: list[IntervalTensors] = []

    def add(self, links: LinkSet) -> IntervalTensors | None:
        """Add the next frame's links; returns the interval tensors to the previous frame."""
        iv = None
        if self._prev is not None:
            iv = interval_tensors(self._prev, links)
            self._iv.append(iv)
        self._t.append(links.t)
        self._n.append(len(links))
        self._M.append(texture(links.vectors))
        self._prev = links
        return iv

    def result(self, t_from: float | None = None, M_ref=None) -> TextureSeries:
        """The series so far.

        Parameters
        ----------
        t_from : float, optional
            Start of the integrals (t*); the first frame's time when omitted.
        M_ref : (2, 2) float64, optional
            Reference texture of U; the first frame's when omitted.

        Raises
        ------
        ValueError
            With fewer than two frames, or when a frame's texture is not positive definite
            (its region has fewer than two non-parallel links).
        """
        if len(self._t) < 2:
            raise ValueError(f"texture series need at least two frames, got {len(self._t)}")
        t = np.asarray(self._t, dtype=np.float64)
        M = np.stack(self._M)
        M_ref = M[0] if M_ref is None else np.asarray(M_ref, dtype=np.float64)
        try:
            logM = logm_spd(M)
            U = 0.5 * (logM - logm_spd(M_ref))
        except ValueError:
            raise ValueError("a frame's texture is not positive definite: the region has too "
                             "few links") from None
        stack = {name: np.stack([getattr(iv, name) for iv in self._iv])
                 for name in ("C", "B", "T", "V", "spin", "P")}
        dil = np.array([iv.dilution for iv in self._iv])
        t_from = float(t[0] if t_from is None else t_from)
        # Jaumann increments ΔU + (H Ω − Ω H) Δt per interval, as a rate, with H = ½ log M at
        # mid-interval: the co-rotation acts on the current texture, not on the constant
        # reference ½ log M_ref, so DU/Dt does not depend on the arbitrary M_ref (a rigidly
        # rotated patch has DU/Dt = 0 even when M_ref is anisotropic).
        dU = np.diff(U, axis=0)
        H = 0.25 * (logM[1:] + logM[:-1])
        W = stack["spin"]
        rate_DU = dU / np.diff(t)[:, None, None] + (H @ W - W @ H)
        return TextureSeries(
            t=t, t_from=t_from, n_links=np.asarray(self._n, np.int64), M=M, M_ref=M_ref, U=U,
            dilution=dil,
            n_appeared=np.array([iv.n_appeared for iv in self._iv], np.int64),
            n_disappeared=np.array([iv.n_disappeared for iv in self._iv], np.int64),
            eps_tot=_cumulative_from(t, stack["V"], t_from),
            int_P=_cumulative_from(t, stack["P"], t_from),
            int_DU=_cumulative_from(t, rate_DU, t_from),
            int_dilution=_cumulative_from(t, dil, t_from),
            **stack)


def texture_series(frames: Iterable, region="auto", t_from: float | None = None,
                   M_ref=None) -> TextureSeries:
    """Texture tensors of a sequence of frames inside a region.

    Parameters
    ----------
    frames : iterable of dict
        Frames in increasing time (a list, or a Trajectory).
    region : str, array-like or Region
        See :func:`t1taichi.analysis.regions.resolve_region`; resolved on the first frame.
    t_from : float, optional
        Start of ε_tot, ∫P, ∫DU/Dt (t*), e.g. the activation time t_pull; first frame if None.
    M_ref : (2, 2) float64, optional
        Reference texture of U; the first frame's when omitted.

    Returns
    -------
    TextureSeries

    Examples
    --------
    >>> from t1taichi.io import open_trajectory                        # doctest: +SKIP
    >>> with open_trajectory("run.h5") as traj:                        # doctest: +SKIP
    ...     s = texture_series(traj, "central", t_from=traj.config["protocol"]["t_pull"])
    >>> s.eps_xx_minus_yy[-1]                                          # doctest: +SKIP
    """
    from t1taichi.analysis.links import links_of_frame
    from t1taichi.analysis.regions import Region, resolve_region

    acc = TextureAccumulator()
    mask = None
    for frame in frames:
        if mask is None:
            reg = region if isinstance(region, Region) else resolve_region(region,
                                                                           frame["cell_type"])
            mask = reg.mask
        acc.add(links_of_frame(frame, mask))
    return acc.result(t_from, M_ref)
