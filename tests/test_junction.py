"""Tests of the single-junction model, t1taichi.junction (SPEC §1; paper eqs. 1–5, Fig. S1).

Solver tolerances are the defaults (rtol = 1e-10, atol = 1e-12) unless a test says otherwise;
the tolerances of the assertions below are justified next to each of them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from t1taichi import junction as J
from t1taichi.config import ConfigError, JunctionParams

P = JunctionParams()                         # Fig. 1C: T_ext = 0.5, beta = 2.5, tau = 10
FC = float(J.contraction_force(P.T_ext, P.beta, P))


# --- closed forms ------------------------------------------------------------------------------

def test_contraction_force_reference_value():
    # The paper quotes F_C ≈ 0.2285 k a (4 digits): the brief's ±1e-4 covers its rounding.
    assert abs(J.contraction_force(0.5, 2.5) - 0.2285) < 1e-4
    # Hand evaluation: m_eq = 1/(1 + exp(-4/3)); closed forms agree to rounding (1e-14).
    me = 1.0 / (1.0 + math.exp(-4.0 / 3.0))
    assert J.m_eq(0.5) == pytest.approx(me, abs=1e-14)
    assert FC == pytest.approx(2.5 * (me - 0.5) - 0.5, abs=1e-14)


def test_m_eq_is_inverse_unbinding_rate():
    p = P.replace(alpha=0.3, T_star=0.4, k0=5.0)
    T = np.linspace(-0.5, 1.5, 41)
    expected = 1.0 / (0.3 + np.exp(5.0 * (0.4 - T)))
    # Same expression evaluated two ways: agreement to double rounding (1e-13 relative).
    np.testing.assert_allclose(J.m_eq(T, p), expected, rtol=1e-13)
    np.testing.assert_allclose(J.m_eq(T, p) * J.F(T, p), 1.0, rtol=1e-13)
    assert J.m_eq(p.T_star, p) == pytest.approx(1.0 / (p.alpha + 1.0), rel=1e-14)
    assert np.all(np.diff(J.m_eq(T, p)) > 0)                 # a sigmoid: increasing in T


def test_critical_beta_makes_contraction_force_vanish():
    T = np.linspace(0.31, 1.0, 50)                           # m_eq > m0 here (alpha = 1)
    bc = J.critical_beta(T)
    np.testing.assert_allclose(bc, T / (J.m_eq(T) - P.m0), rtol=1e-14)
    # F_C is linear in beta with slope m_eq - m0 = O(0.1..0.5): |F_C(beta_c)| ~ 1e-16 * beta_c.
    np.testing.assert_allclose(J.contraction_force(T, bc), 0.0, atol=1e-12)
    assert np.all(J.contraction_force(T, bc * 1.01) > 0)
    assert np.all(J.contraction_force(T, bc * 0.99) < 0)
    assert J.critical_beta(0.5) == pytest.approx(1.7159047085755, rel=1e-12)


def test_critical_beta_inf_and_nan():
    # alpha = 1: m_eq(T*) = 1/2 = m0, and m_eq < m0 below T*: no finite beta contracts.
    assert J.critical_beta(0.3) == math.inf
    assert np.all(np.isinf(J.critical_beta(np.array([0.0, 0.1, 0.29]))))
    assert math.isnan(J.critical_beta(float("nan")))
    # T_ext < 0 with m_eq > m0 (threshold T* below zero): beta_c < 0, every beta >= 0
    # contracts.
    p = P.replace(T_star=-0.2, k0=5.0)
    assert J.critical_beta(-0.1, p) < 0
    assert J.contraction_force(-0.1, 0.0, p) > 0


def test_barrier_length():
    assert J.barrier_length(P) is None                       # B = 0: no fixed length
    for B in (0.1, 0.25, 0.5):
        assert J.barrier_length(P.replace(B=B)) == pytest.approx(1.0 - FC / B, rel=1e-14)
    assert J.barrier_length(P.replace(B=0.1)) < 0            # below threshold: unreachable


def test_jacobian_matches_finite_differences():
    p = P.replace(B=0.17)
    y = np.array([0.8, 0.6, 0.7])
    h = 1e-6
    num = np.empty((3, 3))
    for s in range(3):
        e = np.zeros(3)
        e[s] = h
        num[:, s] = (J.rhs(0.0, y + e, p) - J.rhs(0.0, y - e, p)) / (2 * h)
    # Central differences: error O(h^2 |f'''|) ~ 1e-12 * k0^3 ~ 3e-10; allow 1e-8.
    np.testing.assert_allclose(J.jacobian(y, p), num, atol=1e-8)
    ev = np.linalg.eigvals(J.reduced_jacobian(0.2, 0.7, p, l=0.8))
    assert ev.shape == (2,)


# --- ODE: collapse and long-time length ------------------------------------------------------

def test_collapses_below_threshold_and_not_above():
    assert 0.15 < FC < 0.25
    r = J.simulate(P.replace(B=0.15), 500.0)
    assert r.collapsed and r.l_final == 0.0 and r.t[-1] == r.t_collapse
    # Regression value (measured here; the event time converges with rtol 1e-10 to ~1e-8).
    assert r.t_collapse == pytest.approx(108.567039177, abs=1e-6)
    r = J.simulate(P.replace(B=0.25), 500.0)
    assert not r.collapsed and r.t_collapse is None and r.l.min() > 0


def test_threshold_is_F_C_over_a():
    # l approaches l_eq monotonically from above, so the threshold is sharp: 1 % either side.
    assert J.simulate(P.replace(B=0.99 * FC), 1000.0).collapsed
    r = J.simulate(P.replace(B=1.01 * FC), 3000.0)
    assert not r.collapsed
    assert r.l.min() == pytest.approx(J.barrier_length(r.params), abs=1e-6)


def test_collapse_time_grows_with_barrier():
    times = [J.simulate(P.replace(B=B), 500.0).t_collapse for B in (0.0, 0.05, 0.1, 0.15, 0.2)]
    assert all(t is not None for t in times)
    assert np.all(np.diff(times) > 0)                         # "increasing B slows down"


@pytest.mark.parametrize("B", [0.25, 0.5])
def test_long_time_length_is_l_eq(B):
    p = P.replace(B=B)
    (gb,) = J.fixed_points(p)
    # l -> l_eq exactly: (l_eq, l_eq, m_eq) is a fixed point of the full system (u = 0,
    # T = T_ext).  The approach is governed by the slowest eigenvalue of its Jacobian
    # (-0.0234/t* for B = 0.25: l0 has to relax with l), so after 1500 t* the distance is
    # ~e^-35 ~ 1e-15 and only the solver tolerance (~1e-10) remains; 1e-4 is the brief's bar.
    r = J.simulate(p, 1500.0)
    assert not r.collapsed
    assert abs(r.l_final - gb.l) < 1e-4
    assert abs(r.l_final - gb.l) < 1e-8                       # what the model really gives
    assert abs(r.l_final - r.l0_final) < 1e-8                 # u -> 0
    assert abs(r.m_final - J.m_eq(P.T_ext)) < 1e-8
    assert abs(r.T[-1] - P.T_ext) < 1e-8


def test_approach_rate_is_slowest_eigenvalue():
    p = P.replace(B=0.25)
    (gb,) = J.fixed_points(p)
    lam = float(np.max(gb.eigenvalues.real))
    t = np.linspace(0.0, 700.0, 701)
    r = J.simulate(p, 700.0, t_eval=t)
    d = np.abs(r.l - gb.l)
    # Between t = 300 and 600 the deviation falls from 2e-3 to 2e-6: far above the solver's
    # 1e-10 floor and with the faster modes (-0.14/t*) gone, so the rate matches to 1e-3.
    rate = math.log(d[600] / d[300]) / 300.0
    assert rate == pytest.approx(lam, rel=1e-3)


def test_B0_drifts_at_u_eq_over_tau_v():
    (g0,) = J.fixed_points(P)
    assert g0.u < 0 and g0.dl_dt == pytest.approx(g0.u / P.tau_v)
    r = J.simulate(P, 500.0, t_eval=np.linspace(0.0, 85.0, 851))
    # By t = 70 the transient has decayed as e^(-0.13 t) to < 1e-4 of its size: 1 % is ample.
    slope = (r.l[800] - r.l[700]) / 10.0
    assert slope == pytest.approx(g0.dl_dt, rel=1e-2)


def test_initial_zero_length_is_collapsed():
    r = J.simulate(P.replace(l_init=0.0), 10.0)
    assert r.collapsed and r.t_collapse == 0.0


@pytest.mark.parametrize("kw", [{"t_end": -1.0}, {"t_end": float("nan")}, {"method": "RK45"},
                                {"rtol": 0.0}, {"t_eval": [0.0, 2.0, 1.0]}])
def test_simulate_rejects_bad_options(kw):
    kw = {"t_end": 10.0} | kw
    with pytest.raises(ConfigError):
        J.simulate(P, **kw)


# --- batch -------------------------------------------------------------------------------------

def test_batch_agrees_with_single_solves():
    Bs = [0.0, 0.1, 0.2, 0.25]
    t = np.linspace(0.0, 400.0, 401)
    b = J.simulate_batch(None, {"B": Bs}, 400.0, t_eval=t)
    assert b.shape == (4,)
    assert b.collapsed.tolist() == [True, True, True, False]
    for i, B in enumerate(Bs):
        s = J.simulate(P.replace(B=B), 400.0, t_eval=t)
        assert bool(b.collapsed[i]) == s.collapsed
        # Both solves are error-controlled at rtol 1e-10 but take different steps: states
        # agree to ~1e-9 and collapse times to ~1e-8 (measured); 1e-6 leaves margin.
        if s.collapsed:
            assert b.t_collapse[i] == pytest.approx(s.t_collapse, abs=1e-6)
            n = np.count_nonzero(t < s.t_collapse)
            assert np.all(np.isnan(b.l[i, n:]))              # masked after the T1
        else:
            assert np.isnan(b.t_collapse[i])
            n = t.size
        np.testing.assert_allclose(b.l[i, :n], s.l[:n], atol=1e-6)
        np.testing.assert_allclose(b.m[i, :n], s.m[:n], atol=1e-6)
        assert b.l_final[i] == pytest.approx(s.l_final, abs=1e-6)
        assert b.m_final[i] == pytest.approx(s.m_final, abs=1e-6)


def test_batch_broadcasts_and_sparse_methods():
    b = J.simulate_batch(P, {"B": [[0.0], [0.3]], "beta": [2.0, 2.5]}, 300.0,
                         rtol=1e-8, atol=1e-10)
    assert b.shape == (2, 2) and b.l.shape == (2, 2, 201)
    assert b.params[1, 0].B == 0.3 and b.params[1, 0].beta == 2.0
    for method in ("BDF", "Radau"):
        o = J.simulate_batch(P, {"B": [0.0, 0.3]}, 300.0, method=method, rtol=1e-8,
                             atol=1e-10)
        ref = J.simulate_batch(P, {"B": [0.0, 0.3]}, 300.0, rtol=1e-8, atol=1e-10)
        # Looser solver tolerance (1e-8) here to keep Radau fast; agreement ~1e-6.
        np.testing.assert_allclose(o.t_collapse, ref.t_collapse, atol=1e-4)
        np.testing.assert_allclose(o.l_final, ref.l_final, atol=1e-5)


def test_batch_validates_members():
    with pytest.raises(ConfigError, match="B"):
        J.simulate_batch(P, {"B": [0.1, -0.2]}, 10.0)
    with pytest.raises(ConfigError, match="did you mean 'beta'"):
        J.simulate_batch(P, {"betta": [1.0]}, 10.0)
    with pytest.raises(ConfigError, match="tau_m"):
        J.simulate_batch(P, {"tau_m": [float("nan")]}, 10.0)
    with pytest.raises(ConfigError, match="broadcast"):
        J.simulate_batch(P, {"B": [0.1, 0.2], "beta": [1.0, 2.0, 3.0]}, 10.0)
    with pytest.raises(ConfigError, match="wrong type"):
        J.simulate_batch(P, {"B": ["x"]}, 10.0)
    with pytest.raises(ConfigError, match="empty"):
        J.simulate_batch(P, {"B": []}, 10.0)


# --- (u, m) plane ------------------------------------------------------------------------------

@pytest.mark.parametrize("B", [0.0, 0.1, 0.25, 0.5])
def test_fixed_points_lie_on_both_nullclines(B):
    p = P.replace(B=B)
    fps = J.fixed_points(p)
    assert len(fps) == 1
    fp = fps[0]
    # Roots found by Brent's method at xtol 1e-15: residuals at rounding level, < 1e-10.
    assert abs(J.u_nullcline(fp.m, p) - fp.u) < 1e-10
    assert abs(J.m_nullcline(fp.m, p) - fp.u) < 1e-10
    du, dm = J.reduced_rhs(fp.u, fp.m, p)
    assert abs(du) < 1e-10 and abs(dm) < 1e-10
    assert fp.stable and fp.kind == "stable node"
    if B == 0.0:
        assert fp.name == "G0" and fp.l is None
        assert fp.T == pytest.approx(P.T_ext - fp.u / P.tau_v, abs=1e-12)
    else:
        assert fp.name == "GB" and fp.u == 0.0 and fp.T == P.T_ext
        assert fp.m == pytest.approx(J.m_eq(P.T_ext), abs=1e-15)
        # GB is a fixed point of the full (l, l0, m) system, not only of the section.
        np.testing.assert_allclose(J.rhs(0.0, [fp.l, fp.l, fp.m], p), 0.0, atol=1e-12)


def test_section_nullclines_do_not_depend_on_B():
    m = np.linspace(0.2, 0.95, 20)
    a, b = P.replace(B=0.1), P.replace(B=0.7)
    np.testing.assert_allclose(J.u_nullcline(m, a), J.u_nullcline(m, b), atol=1e-14)
    np.testing.assert_allclose(J.m_nullcline(m, a), J.m_nullcline(m, b), atol=1e-14)
    # Another section l: the nullclines shift by -B (l - l_eq)/(k + zeta/tau_v) in u.
    shift = J.u_nullcline(m, a, l=1.0) - J.u_nullcline(m, a)
    np.testing.assert_allclose(shift, -0.1 * (1.0 - J.barrier_length(a)) / 1.1, atol=1e-14)
    assert np.isnan(J.m_nullcline(1.5, P))                   # m F(T) = 1 needs m < 1/alpha


def test_bistable_junction_has_saddle_between_two_nodes():
    # Fast remodelling (tau_v = 1) makes the B = 0 system bistable: a contracting node with
    # high myosin, a saddle, and an extending node with m ~ 0.
    p = P.replace(tau_v=1.0)
    fps = J.fixed_points(p)
    assert [fp.name for fp in fps] == ["G0_1", "G0_2", "G0_3"]
    assert [fp.kind for fp in fps] == ["stable node", "saddle", "stable node"]
    assert fps[0].dl_dt < 0 < fps[2].dl_dt
    for fp in fps:
        du, dm = J.reduced_rhs(fp.u, fp.m, p)
        assert abs(du) < 1e-10 and abs(dm) < 1e-10


def test_classify():
    assert J.classify([-1.0, -2.0]) == "stable node"
    assert J.classify([-1 + 1j, -1 - 1j]) == "stable focus"
    assert J.classify([1.0, 2.0]) == "unstable node"
    assert J.classify([0.5 + 2j, 0.5 - 2j]) == "unstable focus"
    assert J.classify([-1.0, 1.0]) == "saddle"
    assert J.classify([-1.0, 1 + 1j, 1 - 1j]) == "saddle-focus"
    assert J.classify([0.0, -1.0]) == "non-hyperbolic"
