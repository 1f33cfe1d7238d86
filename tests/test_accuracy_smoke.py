"""Smoke checks of the accuracy study (benchmarks/accuracy, docs/ACCURACY.md): the measured
convergence orders of the integrators on tiny versions of its cases.

Tolerances: an order measured over a ladder of dt halvings in the asymptotic range is within a
few per cent of the true one; [0.7, 1.3] for a first-order method and >= 1.7 for a second-order
one leave room for pre-asymptotic drift while still failing if a scheme gains or loses an
order (a second-order method measured as first order gives ≈ 1, a first-order one as zeroth
order ≈ 0).
"""

import numpy as np
import pytest

from benchmarks.accuracy import junction
from benchmarks.accuracy.common import fit_order, pairwise_orders
from t1taichi.config import JunctionParams


def test_fit_order_recovers_power_laws_and_skips_bad_points():
    dts = [0.4, 0.2, 0.1, 0.05]
    assert fit_order(dts, [3.0 * dt**2 for dt in dts]) == pytest.approx(2.0)
    assert fit_order(dts, [1e-3, float("inf"), 2.5e-4, 1.25e-4]) == pytest.approx(1.0)
    assert fit_order(dts, [1e-3, 1e-12, 1e-12, 1e-12], floor=1e-10) is None
    assert pairwise_orders([0.2, 0.1], [4e-2, 1e-2]) == [pytest.approx(2.0)]


def test_junction_splitting_is_first_order_and_heun_second():
    """Fig. 1C junction: Euler and ``exp`` update myosin with the step-start tension and l0
    with the new length (the reference code's order), a first-order splitting; ``heun``
    corrects every variable with the trapezoid rule and is second order in all of them."""
    r = junction.study(B_values=(0.0, 0.2), dts=(0.005, 0.0025, 0.00125), t_h=40.0,
                       t_end=40.0)
    for integ in ("euler", "exp"):
        order = r["orders"][integ]["state"]
        assert 0.7 <= order <= 1.3, (integ, order)
    for var in ("l", "l0", "m"):
        assert r["orders"]["heun"][var] >= 1.7, (var, r["orders"]["heun"])
    # the errors are real numbers well above the reference's accuracy
    assert all(row["err_state"] > 100 * junction.FLOOR for row in r["rows"])


def test_junction_heun_is_second_order_when_only_the_length_moves():
    """β = 0 and frozen l0, m: the length ODE alone, where the predictor–corrector is
    second order and forward Euler first."""
    p = JunctionParams(beta=0.0, tau_v=1e9, tau_m=1e9)
    r = junction.study(params=p, B_values=(0.1, 0.25), dts=(0.04, 0.02, 0.01), t_h=20.0,
                       t_end=20.0, integrators=("euler", "heun"), fit_max_dt=0.04)
    assert 0.7 <= r["orders"]["euler"]["l"] <= 1.3
    assert r["orders"]["heun"]["l"] >= 1.7


@pytest.mark.slow
def test_hex_pull_phase_vertex_orders():
    """A small hexagonal patch pulled with β = 0: myosin does not act on the vertices, so the
    vertex error is the vertex integrator's — Euler first order, Heun second order."""
    from benchmarks.accuracy.hex_deterministic import sample_run
    from t1taichi.config import ModelParams
    from t1taichi.mesh import hexagonal_patch

    tissue = hexagonal_patch(n_columns=5, n_rows=5)
    params = ModelParams(beta=0.8, f_pull=0.15, noise=0.0)
    dts = (0.1, 0.05, 0.025)
    ref = sample_run(tissue, params, "heun", 0.025 / 8, 1, 10.0, warm=False)
    errs = {}
    for integ in ("euler", "heun"):
        errs[integ] = []
        for dt in dts:
            run = sample_run(tissue, params, integ, dt, 1, 10.0, warm=False)
            assert run["error"] is None and run["n_events"] == 0
            errs[integ].append(float(abs(run["x"] - ref["x"]).max()))
    assert 0.7 <= fit_order(dts, errs["euler"]) <= 1.3, errs
    assert fit_order(dts, errs["heun"]) >= 1.7, errs


@pytest.mark.slow
def test_hex_active_phase_heun_is_second_order():
    """The active phase (activity, viscoelasticity) of a small pulled hexagonal patch: the
    splitting keeps Euler and ``exp`` first order in every variable, ``heun``'s corrector
    makes vertices, rest lengths and myosin second order."""
    from benchmarks.accuracy.hex_deterministic import sample_run
    from t1taichi.config import ModelParams
    from t1taichi.mesh import hexagonal_patch

    params = ModelParams(beta=0.8, f_pull=0.15, noise=0.0)
    pulled = sample_run(hexagonal_patch(n_columns=5, n_rows=5), params, "euler", 0.05, 1,
                        20.0, sample_dt=20.0, warm=False)
    tissue = hexagonal_patch(n_columns=5, n_rows=5)
    tissue.x[:] = pulled["x"][-1]
    dts = (0.04, 0.02, 0.01)
    ref = sample_run(tissue, params, "heun", 0.01 / 8, 2, 10.0, warm=False)
    for integ, lo, hi in (("exp", 0.7, 1.3), ("heun", 1.7, 2.5)):
        runs = [sample_run(tissue, params, integ, dt, 2, 10.0, warm=False) for dt in dts]
        assert all(r["error"] is None and r["n_events"] == 0 for r in runs)
        for key in ("x", "l0", "myosin"):
            errs = [float(np.abs(r[key] - ref[key]).max()) for r in runs]
            assert lo <= fit_order(dts, errs) <= hi, (integ, key, errs)
