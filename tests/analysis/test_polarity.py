"""Tension, myosin and shape tensors and polarisation (t1taichi/analysis/polarity.py)."""

from __future__ import annotations

import numpy as np
import pytest

from t1taichi.analysis.polarity import (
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
