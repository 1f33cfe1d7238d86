"""T1 statistics (t1taichi/analysis/t1stats.py): flicker filter, central T1, orientations."""

from __future__ import annotations

import time

import numpy as np
import pytest

from t1taichi.analysis.t1stats import (
    central_t1,
    filter_flicker,
    first_t1,
    forward_t1s,
    inclusion_cells,
    orientation_histogram,
    t1_orientations,
)
from t1taichi.config import CellType

from .synthetic import BACKWARD, COLLAPSE, FORWARD, central_cells, events, honeycomb

AB_CD = (0, 1, 2, 3)      # cells 0, 1 lose contact, 2, 3 gain it
CD_AB = (2, 3, 1, 0)      # the reverse exchange (order within a pair does not matter)


def test_forward_reverse_forward_within_window_counts_once():
    ev = events([(10.0, COLLAPSE, AB_CD), (10.01, FORWARD, AB_CD), (10.02, COLLAPSE, CD_AB),
                 (10.03, FORWARD, CD_AB), (10.04, COLLAPSE, AB_CD), (10.05, FORWARD, AB_CD)])
    r = filter_flicker(ev, window=1.0)
    assert (r.n_raw, r.n_filtered) == (3, 1)
    assert r.events["t"].tolist() == [10.05]          # the standing exchange is the last one
    assert r.n_collapse == 3 and r.n_backward == 0
    assert len(r.dropped) == 2


def test_outside_the_window_every_exchange_counts():
    ev = events([(10.0, FORWARD, AB_CD), (20.0, FORWARD, CD_AB), (30.0, FORWARD, AB_CD)])
    r = filter_flicker(ev, window=5.0)
    assert (r.n_raw, r.n_filtered) == (3, 3)
    assert filter_flicker(ev, window=10.0).n_filtered == 1     # 10 t* apart: now flickers


def test_collapse_backward_churn_is_never_a_t1():
    ev = events([(1.0 + 0.01 * k, COLLAPSE if k % 2 == 0 else BACKWARD, AB_CD)
                 for k in range(100)])
    r = filter_flicker(ev)
    assert (r.n_raw, r.n_filtered, r.n_collapse, r.n_backward) == (0, 0, 50, 50)


def test_other_quadruples_and_same_direction_repeats_do_not_cancel():
    ev = events([(1.0, FORWARD, AB_CD), (1.01, FORWARD, (4, 5, 6, 7)),
                 (1.02, FORWARD, (0, 1, 4, 5)),            # shares a pair, other four cells
                 (1.03, FORWARD, (6, 7, 4, 5)),            # reverses the second one
                 (1.04, FORWARD, (1, 0, 3, 2))])           # same direction again: no reversal
    r = filter_flicker(ev, window=1.0)
    assert r.kept.tolist() == [True, False, True, False, True]


def test_long_flicker_burst_is_fast_and_nets_out():
    # 3×10⁴ raw records (SPEC §5 scale): one vertex flickers every 2 steps, plus 100 real T1s.
    n = 30_000
    recs = [(100.0 + 0.02 * k, FORWARD, AB_CD if k % 2 == 0 else CD_AB) for k in range(n)]
    recs += [(50.0 + k, FORWARD, (10 + 4 * k, 11 + 4 * k, 12 + 4 * k, 13 + 4 * k))
             for k in range(100)]
    ev = events(recs)
    start = time.perf_counter()
    r = filter_flicker(ev, window=5.0)
    assert time.perf_counter() - start < 2.0
    assert r.n_raw == n + 100
    assert r.n_filtered == 100                  # an even burst cancels out completely


def test_window_validation():
    with pytest.raises(ValueError, match="window"):
        filter_flicker(events([]), window=-1.0)


def test_inclusion_cells_and_central_t1():
    patch = honeycomb(3, 2)
    a, b, c, d = central_cells(patch)
    cells = inclusion_cells(patch.frame(0.0))
    assert cells.central == tuple(sorted((a, b))) and cells.ends == tuple(sorted((c, d)))
    assert len(cells.shoulders) == 4
    plain = patch.copy()
    plain.cell_type[:] = CellType.PASSIVE
    assert inclusion_cells(plain.frame(0.0)) is None

    ev = events([(900.0, FORWARD, (a, b, c, d)),           # during pulling: ignored
                 (1050.0, FORWARD, (7, 8, 9, 10)),          # first T1, not central
                 (1121.0, FORWARD, (b, a, d, c))])          # central, pair order reversed
    t1s = forward_t1s(ev)
    first = first_t1(t1s, t_pull=1000.0)
    assert first.t == 1050.0 and first.time_from_activation == pytest.approx(50.0)
    cen = central_t1(t1s, cells.central, t_pull=1000.0)
    assert cen.time_from_activation == pytest.approx(121.0)      # τ_c
    assert cen.lost == cells.central and cen.gained == tuple(sorted((c, d)))
    assert central_t1(t1s[:2], cells.central, t_pull=1000.0) is None


def test_orientations_and_histogram():
    ev = events([(1.0, FORWARD, AB_CD), (2.0, FORWARD, (4, 5, 6, 7)), (3.0, COLLAPSE, AB_CD)])
    ev["angle_junction_lost"] = [0.01, np.pi - 0.02, np.nan]
    ev["angle_junction_new"] = [np.pi / 2, np.pi / 2 + 0.05, np.nan]
    ev["angle_link_lost"] = [np.pi / 2, np.pi / 2, np.nan]
    ev["angle_link_new"] = [0.0, 0.1, np.nan]
    lost, new = t1_orientations(forward_t1s(ev), "junction")
    centres, counts = orientation_histogram(lost, 18)
    assert counts[0] == 2 and counts.sum() == 2               # 0.01 and π − 0.02 are both ~0
    _, counts_new = orientation_histogram(new, 18)
    assert counts_new[9] == 2 and centres[9] == pytest.approx(np.pi / 2)
    lost_l, _ = t1_orientations(forward_t1s(ev), "link")
    assert np.allclose(lost_l, np.pi / 2)
    with pytest.raises(ValueError):
        t1_orientations(ev, "edge")
