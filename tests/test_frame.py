"""Polygon moments of CSR cells and of half-edge sides (t1taichi/frame.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from t1taichi.frame import csr_sides, polygon_moments, side_moments
from t1taichi.mesh import hexagonal_patch


def test_l_shape_moments_against_its_three_squares():
    # three unit squares at (0.5, 0.5), (1.5, 0.5), (0.5, 1.5), one CCW hexagon
    x = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    area, centroid, shape = polygon_moments(x, [0, 6], np.arange(6), order=2)
    squares = np.array([[0.5, 0.5], [1.5, 0.5], [0.5, 1.5]])
    d = squares - squares.mean(axis=0)
    # each square: I/12 about its own centre, plus the parallel-axis term
    expected = (np.eye(2) / 12.0 + (d[:, :, None] * d[:, None, :])).mean(axis=0)
    assert area[0] == pytest.approx(3.0, rel=1e-14)
    assert np.allclose(centroid[0], [5 / 6, 5 / 6], atol=1e-14)
    assert np.allclose(shape[0], expected, atol=1e-14)


def test_regular_hexagon_shape_and_clockwise_sign():
    ang = np.arange(6) * np.pi / 3
    x = np.stack([np.cos(ang), np.sin(ang)], axis=1) + [3.0, -2.0]
    area, centroid, shape = polygon_moments(x, [0, 6, 12], np.r_[0:6, 5:-1:-1], order=2)
    assert area == pytest.approx([1.5 * np.sqrt(3.0), -1.5 * np.sqrt(3.0)], rel=1e-14)
    assert np.allclose(centroid, [3.0, -2.0], atol=1e-14)
    assert np.allclose(shape, 5 / 24 * np.eye(2), atol=1e-14)   # orientation-independent


def test_far_from_the_origin_keeps_its_precision():
    x = np.array([[0, 0], [2, 0], [2, 1], [0, 1]], float) + 1e8
    area, centroid = polygon_moments(x, [0, 4], np.arange(4))
    assert area[0] == 2.0 and np.array_equal(centroid[0] - 1e8, [1.0, 0.5])


def test_half_edge_sides_give_the_csr_moments():
    t = hexagonal_patch()
    t.x = t.x + np.random.default_rng(0).normal(scale=0.05, size=t.x.shape)
    offsets, verts = t.cell_csr()
    area, centroid = polygon_moments(t.x, offsets, verts)
    inner = t.he_face >= 0
    h_area, h_centroid = side_moments(t.x, t.he_face[inner], t.he_origin[inner],
                                      t.he_dest()[inner], t.n_cells)
    assert np.allclose(h_area, area, rtol=1e-13) and np.allclose(h_centroid, centroid,
                                                                  atol=1e-13)
    assert np.array_equal(t.cell_areas(), h_area)
    assert np.array_equal(t.cell_centroids(), h_centroid)


def test_csr_sides_wrap_and_reject_a_degenerate_cell():
    cell, nxt = csr_sides([0, 3, 7])
    assert cell.tolist() == [0, 0, 0, 1, 1, 1, 1]
    assert nxt.tolist() == [1, 2, 0, 4, 5, 6, 3]
    with pytest.raises(ValueError, match="cell 1 has 2 vertices"):
        csr_sides([0, 3, 5])


def test_importing_the_frame_module_does_not_load_taichi():
    code = "import sys, t1taichi.frame; print('taichi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).parents[1])   # this checkout first
    assert out.stdout.strip() == "False"
