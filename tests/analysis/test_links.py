"""Centroids, links and regions (t1taichi/analysis/links.py, regions.py)."""

from __future__ import annotations

import numpy as np
import pytest

from t1taichi.analysis.links import cell_areas, cell_centroids, links_of_frame, neighbour_pairs
from t1taichi.analysis.regions import resolve_region
from t1taichi.errors import InputError

from .synthetic import SQ3, central_cells, honeycomb


def test_true_polygon_centroid_not_vertex_mean():
    # An L-shaped hexagon: the vertex mean (1.0, 0.833) differs from the area centroid.
    x = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float) + 1e6  # far away
    c = cell_centroids(x, [0, 6], np.arange(6))[0] - 1e6
    # three unit squares at (0.5,0.5), (1.5,0.5), (0.5,1.5): centroid (5/6, 5/6)
    assert np.allclose(c, [5 / 6, 5 / 6], atol=1e-9)            # 1e6 offset costs ~1e-10
    assert cell_areas(x, [0, 6], np.arange(6))[0] == pytest.approx(3.0, rel=1e-12)


def test_honeycomb_centroids_links_and_pairs():
    patch = honeycomb(3, 2)
    f = patch.frame(0.0)
    assert np.allclose(cell_centroids(f["x"], f["cell_offsets"], f["cell_vertices"]),
                       patch.centres, atol=1e-12)
    assert np.allclose(cell_areas(f["x"], f["cell_offsets"], f["cell_vertices"]),
                       1.5 * SQ3, rtol=1e-12)
    links = links_of_frame(f)
    assert np.allclose(np.linalg.norm(links.vectors, axis=1), SQ3)   # neighbours are √3 apart
    assert np.all(links.pairs[:, 0] < links.pairs[:, 1])
    assert np.all(np.diff(links.keys) > 0)
    # a duplicated junction and outside sides do not add links
    ec = np.concatenate([f["edge_cells"], f["edge_cells"][:3]])
    assert len(neighbour_pairs(ec)) == len(links)
    a, b, c, d = central_cells(patch)
    region = resolve_region("active", f["cell_type"])
    pairs = {tuple(p) for p in links_of_frame(f, region.mask).pairs.tolist()}
    expected = {tuple(sorted(p)) for p in ((a, b), (a, c), (a, d), (b, c), (b, d))}
    assert pairs == expected                       # both cells of a link in the region


def test_regions():
    types = np.array([0, 1, 2, 2, 1, 0, 2, 2])
    assert resolve_region("central", types).cells.tolist() == [1, 2, 3, 4, 6, 7]
    assert resolve_region("active", types).cells.tolist() == [2, 3, 6, 7]
    assert resolve_region("all", types).n_cells == 8
    assert resolve_region("auto", types).name == "central"
    assert resolve_region("auto", [0, 2, 2]).name == "active"
    assert resolve_region("auto", [0, 0, 0]).name == "all"
    assert resolve_region([0, 5], types).cells.tolist() == [0, 5]
    assert resolve_region(types == 0, types).cells.tolist() == [0, 5]
    with pytest.raises(InputError, match="unknown region"):
        resolve_region("middle", types)
    with pytest.raises(InputError, match="at least two"):
        resolve_region("active", [0, 0, 2])
    with pytest.raises(InputError, match="indices"):
        resolve_region([0, 9], types)
    patch = honeycomb(3, 2)
    assert resolve_region("central", patch.cell_type).n_cells == 14   # 4 active + 10 buffer
