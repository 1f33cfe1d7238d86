"""Clipped Voronoi cells: the CVT energy's derivatives against finite differences, the
repaired triangulation against Qhull."""

import math

import numpy as np
import pytest

from t1taichi.mesh.clipped_voronoi import ClippedVoronoi
from t1taichi.mesh.voronoi import poisson_points

A0 = 1.5 * math.sqrt(3.0)


def _relaxed_cells(n, seed, lloyd_steps=20):
    side = math.sqrt(n * A0)
    cells = ClippedVoronoi(poisson_points(n, side, 1.0, np.random.default_rng(seed)), side)
    for _ in range(lloyd_steps):
        cells = ClippedVoronoi(cells.centroids, side, previous=cells)
    return cells


def test_gradient_and_hessian_match_finite_differences():
    """Central differences: ∂E/∂p from E, and H from the gradient.

    With h = 1e-6 a, the truncation error is O(h²) ~ 1e-12 and the round-off
    ~ eps·|g|/h ~ 1e-10; 1e-7 of the largest entry leaves a wide margin.
    """
    cells = _relaxed_cells(40, seed=3)
    p, side, h = cells.pts, cells.side, 1e-6
    g, hess = cells.gradient(), cells.hessian().toarray()
    assert np.abs(hess - hess.T).max() < 1e-12 * np.abs(hess).max()
    g_fd, h_fd = np.zeros_like(g), np.zeros_like(hess)
    for k in range(len(g)):
        z = p.ravel().copy()
        z[k] += h
        plus = ClippedVoronoi(z.reshape(-1, 2), side)
        z[k] -= 2 * h
        minus = ClippedVoronoi(z.reshape(-1, 2), side)
        g_fd[k] = (plus.energy - minus.energy) / (2 * h)
        h_fd[:, k] = (plus.gradient() - minus.gradient()) / (2 * h)
    assert np.abs(g - g_fd).max() < 1e-7 * np.abs(g).max()
    assert np.abs(hess - h_fd).max() < 1e-7 * np.abs(hess).max()


def test_repaired_triangulation_matches_qhull():
    cells = _relaxed_cells(200, seed=4)
    rng = np.random.default_rng(0)
    flipped = 0
    for amp in (1e-4, 1e-2, 0.1, 0.3):
        q = np.clip(cells.pts + amp * rng.standard_normal(cells.pts.shape), 1e-3,
                    cells.side - 1e-3)
        repaired = ClippedVoronoi(q, cells.side, previous=cells)
        fresh = ClippedVoronoi(q, cells.side)
        flipped += repaired.simplices is not cells.simplices
        assert repaired.energy == pytest.approx(fresh.energy, rel=1e-12)
        assert np.allclose(repaired.mass, fresh.mass, rtol=0, atol=1e-12)
        assert np.allclose(repaired.offset, fresh.offset, rtol=0, atol=1e-12)
    assert flipped >= 2
