"""The random CVT patch: convergence checked independently, determinism, errors."""

import math
import warnings

import numpy as np
import pytest

from t1taichi.config import CellType
from t1taichi.mesh import cvt, random_patch

A0 = 1.5 * math.sqrt(3.0)


def _check_cvt(t, tol, side):
    """The tissue is the clipped Voronoi tessellation of ``t.cvt_points`` and each point is
    within ``tol`` of its polygon's centroid; checked from the polygons alone."""
    t.validate()
    p = t.cvt_points
    assert p.shape == (t.n_cells, 2)
    # the polygon centroids (not the solver's fan sums); 1e-9 allows for the vertex merging
    assert np.hypot(*(t.cell_centroids() - p).T).max() <= tol + 1e-9
    assert t.lloyd_shift <= tol
    # Voronoi: both ends of every interior junction are equidistant from its two points
    ev, ec = t.edge_vertices(), t.edge_cells()
    inner = (ec >= 0).all(axis=1)
    for end in (0, 1):
        x = t.x[ev[inner, end]]
        d0 = np.hypot(*(x - p[ec[inner, 0]]).T)
        d1 = np.hypot(*(x - p[ec[inner, 1]]).T)
        assert np.abs(d0 - d1).max() < 1e-8
    # each cell contains its point and the cells tile the box
    assert np.all(t.cell_areas() > 0)
    assert t.cell_areas().sum() == pytest.approx(side * side, rel=1e-12)
    # types and pulls follow the walls
    on_wall = np.zeros(t.n_vertices, bool)
    for d in (0, 1):
        on_wall |= (t.x[:, d] == 0.0) | (t.x[:, d] == side)
    offsets, verts = t.cell_csr()
    touches = np.add.reduceat(on_wall[verts].astype(int), offsets[:-1]) > 0
    assert np.array_equal(t.cell_type == CellType.PASSIVE, touches)
    assert np.array_equal(t.cell_type == CellType.ACTIVE, ~touches)
    assert np.array_equal(t.vertex_pull == -1, t.x[:, 0] == 0.0)
    assert np.array_equal(t.vertex_pull == 1, t.x[:, 0] == side)


def test_newton_patch_is_a_converged_cvt():
    t = random_patch(300, seed=2)
    _check_cvt(t, 5e-5, math.sqrt(300 * A0))
    assert set(np.unique(t.vertex_degree())) <= {2, 3}


def test_lloyd_reaches_the_same_criterion():
    t = random_patch(60, seed=1, method="lloyd", tol=1e-4)
    _check_cvt(t, 1e-4, math.sqrt(60 * A0))
    newton = random_patch(60, seed=1, tol=1e-4)
    _check_cvt(newton, 1e-4, math.sqrt(60 * A0))
    assert newton.lloyd_iterations < t.lloyd_iterations


def test_given_box_and_length_unit():
    t = random_patch(50, seed=0, a=0.5, box=8.0, tol=1e-4)
    _check_cvt(t, 1e-4 * 0.5, 8.0)


def test_tiled_start_for_large_patches(monkeypatch):
    # a 400-cell patch cut into 2 x 2 tiles, as 3200 cells would be by default
    monkeypatch.setattr(cvt, "TILE_CELLS", 100)
    t = random_patch(400, seed=5)
    _check_cvt(t, 5e-5, math.sqrt(400 * A0))


def test_tiles_method_relaxes_the_seams_whatever_the_workers(monkeypatch):
    # 2 x 2 tiles of 100 cells, each a CVT to 1e-2 a, then 10 Lloyd steps over the box
    monkeypatch.setattr(cvt, "TILE_CELLS", 100)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no global criterion: nothing to warn about
        one = random_patch(400, seed=5, method="tiles", tol=1e-2)
        two = random_patch(400, seed=5, method="tiles", tol=1e-2, workers=2)
    assert np.array_equal(one.x, two.x) and np.array_equal(one.he_origin, two.he_origin)
    one.validate()
    assert one.lloyd_iterations == 10
    # the tiles leave the seams 0.047 a off (measured); 10 Lloyd steps take them to 0.021 a
    assert one.lloyd_shift < 0.03
    assert np.hypot(*(one.cell_centroids() - one.cvt_points).T).max() < 0.03


def test_tiles_method_on_one_tile_is_newton():
    a, b = random_patch(60, seed=1, method="tiles"), random_patch(60, seed=1)
    assert np.array_equal(a.x, b.x)


def test_deterministic():
    a, b = random_patch(120, seed=7), random_patch(120, seed=7)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.he_origin, b.he_origin)
    c = random_patch(120, seed=8)
    assert c.x.shape != a.x.shape or not np.array_equal(c.x, a.x)


def test_not_converged_warns_and_records():
    with pytest.warns(RuntimeWarning, match="raise max_iter or tol"):
        t = random_patch(60, seed=1, max_iter=3)
    assert t.lloyd_iterations == 3 and t.lloyd_shift > 5e-5
    t.validate()


def test_progress_goes_to_stderr(capsys):
    random_patch(30, seed=0, tol=1e-3, progress=True)
    out = capsys.readouterr()
    assert "random_patch (newton)" in out.err and out.out == ""


@pytest.mark.parametrize("kwargs, match", [
    ({"n_cells": 3}, "n_cells = 3"),
    ({"n_cells": 10.0}, "n_cells = 10.0"),
    ({"n_cells": True}, "n_cells = True"),
    ({"a": 0.0}, "a = 0.0"),
    ({"a": float("nan")}, "a = nan"),
    ({"box": -1.0}, "box = -1.0"),
    ({"box": "10"}, "box = '10'"),
    ({"box": 3.0}, "too small for 60 points"),
    ({"tol": 0.0}, "tol = 0.0"),
    ({"max_iter": -1}, "max_iter = -1"),
    ({"max_iter": 2.5}, "max_iter = 2.5"),
    ({"method": "bfgs"}, "method = 'bfgs'"),
    ({"workers": 0}, "workers = 0"),
])
def test_bad_arguments(kwargs, match):
    args = {"n_cells": 60, **kwargs}
    with pytest.raises(ValueError, match=match):
        random_patch(**args)
