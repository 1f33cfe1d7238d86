"""Graner tensors (t1taichi/analysis/texture.py) on synthetic lattices with exact answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm, logm

from t1taichi.analysis.links import links_of_frame
from t1taichi.analysis.regions import resolve_region
from t1taichi.analysis.texture import (
    expm_sym,
    interval_tensors,
    logm_spd,
    principal_axes,
    texture,
    texture_series,
)
from t1taichi.config import CellType

from .synthetic import central_cells, honeycomb


def _moved(patch, F, n, dt=1.0, t1_at=None, t1_length=None, t1_pair=None):
    """Frames 0..n−1 at t = k dt of a patch mapped by x → F x between frames; a T1 of the
    central pair (or ``t1_pair``) is done just before frame ``t1_at``."""
    p = patch.copy()
    pair = t1_pair or central_cells(patch)[:2]
    frames = []
    for k in range(n):
        if k == t1_at:
            p.t1(*pair, new_length=t1_length)
        frames.append(p.frame(k * dt))
        p.x = p.x @ np.asarray(F).T
    return frames


def _axial(a, b):
    """Distance between two orientations (radians, modulo π)."""
    d = np.mod(np.asarray(a) - np.asarray(b), np.pi)
    return np.minimum(d, np.pi - d)


def _cayley(F, dt):
    """(2/Δt)(F − I)(F + I)⁻¹: the velocity gradient the time-centred C and M_c recover."""
    eye = np.eye(2)
    return 2.0 / dt * (F - eye) @ np.linalg.inv(F + eye)


# ---------------------------------------------------------------------------------------------
# closed-form matrix functions


def _by_eigh(M, f):
    """f(M) for symmetric M through numpy's eigendecomposition (the reference)."""
    w, Q = np.linalg.eigh(M)
    return Q @ np.diag(f(w)) @ Q.T


def test_logm_expm_closed_forms_match_eigendecomposition_and_invert():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(50, 2, 2))
    M = A @ np.swapaxes(A, 1, 2) + 0.05 * np.eye(2)           # SPD, some very anisotropic
    M = np.concatenate([M, [np.eye(2) * 2.5, np.diag([1.0, 1.0 + 1e-9])]])   # r → 0 branch
    L = logm_spd(M)
    for m, l in zip(M, L, strict=True):
        # eigh is backward stable: ~1e-15 relative on these well-conditioned 2×2s
        assert np.allclose(l, _by_eigh(m, np.log), rtol=1e-10, atol=1e-12)
    assert np.allclose(L[0], logm(M[0]).real, atol=1e-12)     # and scipy agrees
    assert np.allclose(expm_sym(L), M, rtol=1e-12, atol=1e-12)
    S = 0.5 * (A + np.swapaxes(A, 1, 2))
    for s, e in zip(S, expm_sym(S), strict=True):
        assert np.allclose(e, _by_eigh(s, np.exp), rtol=1e-12, atol=1e-14)
    assert np.allclose(expm_sym(S[0]), expm(S[0]), rtol=1e-12)
    with pytest.raises(ValueError, match="positive definite"):
        logm_spd(np.diag([1.0, -1.0]))


def test_principal_axes():
    R = np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
    values, angles = principal_axes(R @ np.diag([2.0, -1.0]) @ R.T)
    assert np.allclose(values, [2.0, -1.0]) and np.allclose(angles, [0.3, 0.3 + np.pi / 2])


# ---------------------------------------------------------------------------------------------
# affine motion of a lattice: V, U exactly


@pytest.mark.parametrize("G", [
    [[0.03, 0.01], [-0.02, -0.01]],     # general: stretch, shear, rotation
    [[0.0, 0.05], [0.0, 0.0]],          # simple shear
])
def test_affine_flow_gives_V_equal_sym_G(G):
    G = np.asarray(G)
    patch = honeycomb(3, 2)
    dt = 0.5
    F = expm(G * dt)
    frames = _moved(patch, F, 6, dt)
    s = texture_series(frames, "all")
    # Exact identity for any affine map between frames (ℓ̄ used in both C and M_c):
    Gc = _cayley(F, dt)
    assert np.allclose(s.V, 0.5 * (Gc + Gc.T), rtol=0, atol=1e-13)
    assert np.allclose(s.spin, 0.5 * (Gc - Gc.T), rtol=0, atol=1e-13)
    # For F = exp(G Δt): Cayley(F) = (2/Δt) tanh(G Δt/2) = G − G³Δt²/12 + …, |G| ≈ 0.05 and
    # Δt = 0.5 give |G|³Δt²/12 ≈ 3e-6, so sym G holds to 1e-5.
    assert np.allclose(s.V, 0.5 * (G + G.T), rtol=0, atol=1e-5)
    assert np.all(s.T == 0) and np.all(s.P == 0)             # no topology change


def test_forward_euler_map_is_cayley_exact():
    """x → (I + G dt) x: V is exactly sym of G (I + G dt/2)⁻¹, within O(|G|² dt) of sym G."""
    G = np.array([[0.02, 0.01], [0.0, -0.03]])
    dt = 1.0
    frames = _moved(honeycomb(3, 2), np.eye(2) + G * dt, 4, dt)
    V = texture_series(frames, "all").V
    H = G @ np.linalg.inv(np.eye(2) + 0.5 * G * dt)
    assert np.allclose(V, 0.5 * (H + H.T), atol=1e-13)
    assert np.allclose(V, 0.5 * (G + G.T), atol=np.abs(G).max() ** 2 * dt)


def test_rigid_rotation_gives_zero_V_and_zero_corotational_U():
    th = 0.05
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    frames = _moved(honeycomb(3, 2), R, 11)
    s = texture_series(frames, "all")
    assert np.abs(s.V).max() < 1e-14                          # Cayley(R) is antisymmetric
    assert np.allclose(s.spin[:, 1, 0], 2 * np.tan(th / 2), atol=1e-14)
    # U itself rotates with the (slightly anisotropic) finite patch but its Jaumann rate is 0;
    # the midpoint rule and the Cayley spin leave O(θ³ |U|) ≈ 1.3e-4 · 5e-3 per interval,
    # 10 intervals: < 1e-5 (measured 2.9e-6; corotating ½ log M_ref too would give 5e-3).
    assert np.abs(s.U).max() > 4e-3
    assert np.abs(s.int_DU).max() < 1e-5
    assert np.abs(s.eps_tot).max() < 1e-13


def test_uniform_stretch_gives_U_log_lambda():
    patch = honeycomb(3, 2)
    M0 = texture(links_of_frame(patch.frame(0.0)).vectors)
    assert abs(M0[0, 1]) < 1e-12 * M0[0, 0]      # mirror-symmetric patch: M0 is diagonal
    lx, ly = 1.3, 0.8
    n = 5                                        # five equal steps of λ^(1/4)
    F = np.diag([lx ** 0.25, ly ** 0.25])
    s = texture_series(_moved(patch, F, n), "all")
    # M = F M0 Fᵀ commutes with M0 (both diagonal), so U = log F exactly.
    assert np.allclose(s.U[-1], np.diag(np.log([lx, ly])), atol=1e-13)
    assert np.allclose(s.U[2], np.diag(0.5 * np.log([lx, ly])), atol=1e-13)
    # ∫V with the Cayley rate: 2 tanh(log s / 2) per step, → log λ as steps refine.
    exact = 4 * 2 * np.tanh(np.log(np.diag(F)) / 2)
    assert np.allclose(np.diag(s.eps_tot[-1]), exact, atol=1e-13)
    assert np.allclose(np.diag(s.eps_tot[-1]), np.log([lx, ly]), rtol=2e-3)


# ---------------------------------------------------------------------------------------------
# topology: one T1


def _t1_interval(region="all", pair=None):
    patch = honeycomb(3, 2)
    before = patch.frame(0.0)
    after_patch = patch.copy()
    a, b, c, d = after_patch.t1(*(pair or central_cells(patch)[:2]))
    after = after_patch.frame(2.0)
    mask = resolve_region(region, before["cell_type"]).mask
    l0, l1 = links_of_frame(before, mask), links_of_frame(after, mask)
    return interval_tensors(l0, l1), l0, l1, (a, b, c, d)


def test_t1_tensor_sign_and_directions():
    iv, l0, l1, (a, b, c, d) = _t1_interval("all")
    assert iv.n_appeared == iv.n_disappeared == 1
    assert sorted(iv.appeared[0]) == sorted((c, d))
    assert sorted(iv.disappeared[0]) == sorted((a, b))
    new = l1.vectors[(l1.pairs == sorted((c, d))).all(axis=1)][0]
    gone = l0.vectors[(l0.pairs == sorted((a, b))).all(axis=1)][0]
    n_tot = 0.5 * (len(l0) + len(l1))
    assert np.allclose(iv.T * n_tot * iv.dt, np.outer(new, new) - np.outer(gone, gone),
                       atol=1e-13)
    # Central T1 of the symmetric patch: lost link vertical, new link horizontal (exactly).
    values, angles = principal_axes(iv.T)
    assert values[0] > 0 > values[1]
    assert _axial(angles[0], 0.0) < 1e-12                           # appeared: along x
    assert _axial(angles[1], np.pi / 2) < 1e-12                     # disappeared: along y
    # P = −¼(M⁻¹T + TM⁻¹): the lost vertical contact means extension along y, contraction
    # along x (convergence–extension against a pull along x).
    assert iv.P[0, 0] < 0 < iv.P[1, 1]


def test_t1_tensor_trace_sign_of_single_links():
    # Region without cell a: only the appeared link (c, d) counts → T ⪰ 0, trace > 0.
    patch = honeycomb(3, 2)
    a, b, c, d = central_cells(patch)
    everyone = np.ones(len(patch.cells), bool)
    for drop, sign in ((a, +1), (c, -1)):
        mask = everyone.copy()
        mask[drop] = False
        iv, *_ = _t1_interval(mask)
        assert iv.n_appeared + iv.n_disappeared == 1
        assert np.sign(np.trace(iv.T)) == sign
        values, angles = principal_axes(sign * iv.T)
        assert values[1] == pytest.approx(0.0, abs=1e-14)          # rank one
        expected = 0.0 if sign > 0 else np.pi / 2                 # (c, d) along x; (a, b) y
        assert _axial(angles[0], expected) < 1e-12


def test_oblique_t1_eigen_directions_follow_the_links():
    # A 60° junction: the lower central cell and the right end cell.
    patch = honeycomb(3, 2)
    a, _, _, d = central_cells(patch)
    iv, l0, l1, (a_, b_, c_, d_) = _t1_interval("all", pair=(a, d))
    new = l1.vectors[(l1.pairs == sorted((c_, d_))).all(axis=1)][0]
    gone = l0.vectors[(l0.pairs == sorted((a_, b_))).all(axis=1)][0]
    assert np.degrees(np.arctan2(gone[1], gone[0])) % 180 == pytest.approx(30.0, abs=1e-9)
    values, angles = principal_axes(iv.T)
    ang = np.mod(np.arctan2([new[1], gone[1]], [new[0], gone[0]]), np.pi)
    # The new link is not exactly ⊥ the lost one after the cells reshape (here within 3°);
    # T's eigenvectors then lie within that tilt of the two links.
    tilt = abs(abs(ang[0] - ang[1]) - np.pi / 2)
    assert tilt < np.radians(3)
    assert _axial(angles[0], ang[0]) < tilt + 1e-9 and _axial(angles[1], ang[1]) < tilt + 1e-9


# ---------------------------------------------------------------------------------------------
# V ≈ DU/Dt + P


def _balance_run(G, region="central", t1=True, pair=None, n=41):
    patch = honeycomb(4, 3)
    frames = _moved(patch, expm(np.asarray(G)), n, 1.0, t1_at=n // 2 if t1 else None,
                    t1_pair=pair)
    return texture_series(frames, region)


def test_balance_deformation_and_t1_along_axes():
    # Stretch along x, T1 of the central (horizontal) junction: every tensor is diagonal.
    s = _balance_run([[0.005, 0.0], [0.0, -0.005]])
    P = s.int_P[-1]
    assert P[0, 0] < -0.05 and P[1, 1] > 0.03            # one T1 among ~30 links: |∫P| ~ 0.06
    res = np.abs(s.balance_residual()[-1]).max()
    # Residual: inside the T1 interval V is normalised over the 28 conserved links and U over
    # all 29, an O(1/N) ≈ 3 % error on that interval's non-affine strain (≈ 0.015 from the
    # four cells reshaping; 6e-4 measured for the T1 alone), plus the midpoint rule for the
    # log of the jump (δ = |ΔM|/|M| ≈ 0.2: δ³/24 ≈ 3e-4). Measured 1.0e-3 in total.
    assert res < 2e-3
    # The printed eq. (S17), P' = +½(M⁻¹T + TM⁻¹) = −2P, misses by ~3|∫P|:
    res_printed = np.abs(s.eps_tot[-1] - s.int_DU[-1] + 2 * P).max()
    assert res_printed > 0.1
    # and so does the sign-corrected but unhalved −½(M⁻¹T + TM⁻¹) = 2P (by ≈ |∫P|):
    assert np.abs(s.eps_tot[-1] - s.int_DU[-1] - 2 * P).max() > 0.03


def test_balance_with_shear_and_rotation():
    s = _balance_run([[0.005, 0.002], [0.0, -0.004]])
    res = np.abs(s.balance_residual()[-1]).max()
    # Besides the T1 term above, the Jaumann rate of U = ½ log M differs from V by
    # O(|U| |Ω| t) for an anisotropic texture (log-spin vs. vorticity): 1.2e-3 measured for
    # this flow without any T1.  Together < 2.5e-3 against |∫P| ≈ 0.06, |ε| ≈ 0.2.
    assert res < 2.5e-3
    no_t1 = _balance_run([[0.005, 0.002], [0.0, -0.004]], t1=False)
    assert np.abs(no_t1.int_P).max() == 0
    assert np.abs(no_t1.balance_residual()[-1]).max() < 1.5e-3


def test_balance_border_t1_needs_the_dilution_term():
    # The region misses cell a, so the T1 adds the link (c, d) and removes none: N changes.
    patch = honeycomb(4, 3)
    a = central_cells(patch)[0]
    mask = patch.cell_type > CellType.PASSIVE
    mask[a] = False
    frames = _moved(patch, expm(np.diag([0.004, -0.004])), 21, 1.0, t1_at=10)
    s = texture_series(frames, mask)
    assert s.int_dilution[-1] == pytest.approx(0.5 * np.log(s.n_links[-1] / s.n_links[0]))
    assert s.int_dilution[-1] > 0
    with_d = np.abs(s.balance_residual(dilution=True)[-1]).max()
    without = s.balance_residual(dilution=False)[-1]
    # One link of |ℓ|² ≈ 9 joins Σℓ² ≈ 35 (δ ≈ 0.26): the midpoint rule for ½ log(1 + δ)
    # leaves δ³/24 ≈ 7e-4, the T1-interval term of the test above ≈ 2e-3 (the four cells'
    # reshaping weighs more in this smaller region); measured 2.8e-3.
    assert with_d < 4e-3
    # The dilution term (½ log(24/23) ≈ 0.021) is isotropic: it moves the trace only, so
    # ε_xx − ε_yy balances without it just as well.
    assert abs(without[0, 0] - without[1, 1]) < 4e-3
    assert np.abs(without).max() > 5 * with_d


def test_integrals_start_at_activation():
    G = np.diag([0.01, -0.01])
    frames = _moved(honeycomb(3, 2), expm(G * 2.0), 11, dt=2.0)
    s = texture_series(frames, "all", t_from=5.0)     # inside the interval [4, 6]
    rate = s.V[0, 0, 0]
    assert s.eps_tot[2, 0, 0] == pytest.approx(0.0 + rate * (4.0 - 5.0), abs=1e-15)
    assert s.eps_tot[3, 0, 0] == pytest.approx(rate * 1.0, rel=1e-12)
    assert s.eps_xx_minus_yy[-1] == pytest.approx(2 * rate * 15.0, rel=1e-12)
    assert s.window_mean(s.eps_xx_minus_yy, 14.0, 1.0) == pytest.approx(2 * rate * 9.0,
                                                                        rel=1e-9)
    assert s.window_mean(s.eps_xx_minus_yy, 19.5, 1.0) is None


def test_balance_many_t1s_noise_and_shear():
    """Ten T1s of random junctions (all orientations), vertex noise, shear and rotation."""
    rng = np.random.default_rng(1)
    patch = honeycomb(6, 5)
    G = np.array([[-0.003, 0.001], [0.0005, 0.003]])
    used, frames = set(), []
    for k in range(81):
        if k % 8 == 4:
            _, ec = patch.edges()
            for e in rng.permutation(len(ec)):
                a, b = (int(c) for c in ec[e])
                if a < 0 or b < 0 or min(len(patch.cells[a]), len(patch.cells[b])) <= 4:
                    continue
                shared = [v for v in patch.cells[a] if v in patch.cells[b]]
                around = {c for c, ids in enumerate(patch.cells) if set(shared) & set(ids)}
                if len(around) == 4 and not around & used:    # four fresh interior cells
                    used |= set(patch.t1(a, b))
                    break
        frames.append(patch.frame(float(k)))
        patch.x = patch.x @ expm(G).T + 0.002 * rng.normal(size=patch.x.shape)
    s = texture_series(frames, "all")
    assert s.n_appeared.sum() == s.n_disappeared.sum() == 10
    P = s.int_P[-1]
    assert np.abs(P).max() > 0.01                            # measured 0.013
    # With ~180 cells each T1 is a small jump (δ ≈ 0.01): measured residual 8e-4, mostly
    # the O(|U||Ω| t) Jaumann term of this sheared flow (|ε| ≈ 0.25).
    assert np.abs(s.balance_residual()[-1]).max() < 1.5e-3
    # −2P (the printed eq. S17) would leave 0.04
    assert np.abs(s.eps_tot[-1] - s.int_DU[-1] + 2 * P).max() > 0.03
