"""Tension, myosin and shape tensors, polarisation, bootstrap (t1taichi/analysis/polarity.py)."""

from __future__ import annotations

import numpy as np
import pytest

from t1taichi.analysis.polarity import (
    bootstrap_ci,
    cell_myosin_tensors,
    cell_shape_tensors,
    cell_tension_tensors,
    polarisation,
    polarity_series,
    tissue_tensors,
)

from .synthetic import SQ3, honeycomb


def test_uniform_tension_on_regular_hexagons_is_isotropic():
    f = honeycomb(3, 2).frame(0.0, tension=lambda pair, length: 0.3)
    sigma = cell_tension_tensors(f)
    # Σ over six unit sides of l̂⊗l = 3 I, area 3√3/2: σ = (2/√3) T I for every cell.
    assert np.allclose(sigma, 2 / SQ3 * 0.3 * np.eye(2), atol=1e-14)
    pol = polarisation(tissue_tensors(f)["tension"])
    assert abs(pol.p) < 1e-13 and pol.xx == pytest.approx(0.5)


def test_myosin_tensor_uses_each_cells_own_side():
    patch = honeycomb(3, 2)
    f = patch.frame(0.0)
    ev, ec = f["edge_vertices"], f["edge_cells"]
    d = f["x"][ev[:, 1]] - f["x"][ev[:, 0]]
    horizontal = np.abs(d[:, 1]) < 1e-9
    f["myosin"] = np.zeros((len(ev), 2))
    f["myosin"][horizontal, 0] = 1.0                          # only on the side of ec[:, 0]
    mu = cell_myosin_tensors(f)
    area = 1.5 * SQ3
    for cell in range(len(patch.cells)):
        n_own = np.count_nonzero(horizontal & (ec[:, 0] == cell))
        assert np.allclose(mu[cell], n_own / area * np.diag([1.0, 0.0]), atol=1e-14)
    pol = polarisation(tissue_tensors(f)["myosin"])
    assert pol.p == pytest.approx(1.0) and pol.angle == pytest.approx(0.0)


def test_shape_tensor_and_stretch_polarisation():
    patch = honeycomb(3, 2)
    S = cell_shape_tensors(patch.frame(0.0))
    assert np.allclose(S, 5 / 24 * np.eye(2), atol=1e-14)   # regular hexagon, side 1
    lam = 1.2
    patch.x = patch.x * [lam, 1 / lam]
    pol = polarisation(tissue_tensors(patch.frame(0.0))["shape"])
    assert pol.p == pytest.approx(np.tanh(2 * np.log(lam)), rel=1e-12)
    assert pol.angle == pytest.approx(0.0, abs=1e-12)
    patch.x = patch.x @ np.array([[0.0, -1.0], [1.0, 0.0]]).T   # turn by 90°
    pol = polarisation(tissue_tensors(patch.frame(0.0))["shape"])
    assert pol.angle == pytest.approx(np.pi / 2, abs=1e-12)


def test_polarity_series_region_mask():
    patch = honeycomb(3, 2)
    frames = [patch.frame(t, tension=lambda pair, length, t=t: t + 1.0) for t in (0.0, 1.0)]
    s = polarity_series(frames, "active")
    assert s["tension"].shape == (2, 2, 2)
    assert np.allclose(s["tension"][1], 2 / SQ3 * 2.0 * np.eye(2))


def test_bootstrap_ci_seeded_and_sensible():
    rng = np.random.default_rng(0)
    x = rng.normal(1.0, 2.0, size=400)
    a = bootstrap_ci(x, seed=7)
    b = bootstrap_ci(x, seed=7)
    c = bootstrap_ci(x, seed=8)
    assert (a.low, a.high) == (b.low, b.high) and (a.low, a.high) != (c.low, c.high)
    assert a.low < a.value < a.high and a.value == pytest.approx(x.mean())
    # the 95 % interval of a mean is ≈ ±1.96 s/√n; 10³ resamples estimate it to ≈ 10 %
    assert a.high - a.low == pytest.approx(2 * 1.96 * x.std() / 20, rel=0.15)
    const = bootstrap_ci(np.full(10, 3.0))
    assert const.low == const.value == const.high == 3.0
    traces = np.stack([np.linspace(0, 1, 5) + k for k in range(6)])
    traces[0, 2] = np.nan                                     # a member without a value
    tr = bootstrap_ci(traces, n_resamples=200)
    assert tr.value.shape == (5,) and np.all(tr.low <= tr.high)
    with pytest.raises(ValueError):
        bootstrap_ci([1.0, 2.0], confidence=1.5)
