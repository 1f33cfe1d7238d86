"""Junction traces by cell pair through a T1 (t1taichi/analysis/junctions.py)."""

from __future__ import annotations

import numpy as np

from t1taichi.analysis.junctions import inclusion_traces, junction_traces, junction_values
from t1taichi.config import CellType

from .synthetic import central_cells, honeycomb


def _myosin(c, other):
    """Distinct myosin on every side: side of c facing `other`."""
    return c + 0.001 * (other + 1)


def _frames():
    patch = honeycomb(3, 2)
    a, b, c, d = central_cells(patch)
    frames = []
    for k in range(6):
        if k == 3:
            patch.t1(a, b, new_length=0.4)
        frames.append(patch.frame(10.0 * k, myosin=_myosin,
                                  tension=lambda pair, length, k=k: k + 0.1 * length))
    return frames, (a, b, c, d)


def test_values_follow_the_cell_pair_and_side():
    frames, (a, b, c, d) = _frames()
    v = junction_values(frames[0], [(a, b), (b, a), (c, d)])
    assert v["exists"].tolist() == [True, True, False]
    assert np.allclose(v["length"][:2], 1.0)                   # a hexagon side
    assert np.allclose(v["l0"][:2], 0.9)
    assert np.allclose(v["myosin"][0], [_myosin(a, b), _myosin(b, a)])
    assert np.allclose(v["myosin"][1], [_myosin(b, a), _myosin(a, b)])   # order follows pair
    assert np.all(np.isnan(v["myosin"][2])) and np.isnan(v["tension"][2])


def test_traces_are_nan_where_the_junction_does_not_exist():
    frames, (a, b, c, d) = _frames()
    tr = junction_traces(frames, [(a, b), (c, d)])
    assert tr.exists[:, 0].tolist() == [True, True, True, False, False, False]
    assert tr.exists[:, 1].tolist() == [False, False, False, True, True, True]
    assert np.all(np.isnan(tr.length[3:, 0])) and np.all(np.isnan(tr.length[:3, 1]))
    assert np.allclose(tr.length[3:, 1], 0.4)
    assert np.allclose(tr.tension[:, 0][:3], np.arange(3) + 0.1)
    assert np.allclose(tr.t, 10.0 * np.arange(6))


def test_inclusion_traces_through_the_t1():
    frames, (a, b, c, d) = _frames()
    inc = inclusion_traces(frames)
    assert set(inc.cells.central) == {a, b} and set(inc.cells.ends) == {c, d}
    thr = inc.through_t1()
    assert thr["which"].tolist() == [0, 0, 0, 1, 1, 1]
    assert np.allclose(thr["length"], [1, 1, 1, 0.4, 0.4, 0.4])
    lo, hi = inc.cells.ends
    assert np.allclose(thr["myosin"][-1], [_myosin(lo, hi), _myosin(hi, lo)])
    # the four shoulders exist throughout; myosin on the central cell's side first
    assert inc.shoulders.exists.all()
    ca, ce = inc.shoulders.pairs[0]
    assert ca in (a, b) and ce in (c, d)
    assert np.allclose(inc.shoulders.myosin[0, 0], [_myosin(ca, ce), _myosin(ce, ca)])
    stats = inc.shoulder_stats()
    assert np.allclose(stats["length_mean"][:3], 1.0) and np.allclose(stats["length_std"][:3], 0)
    assert stats["length_mean"][4] != 1.0                       # shoulders stretch after it
    assert stats["myosin_mean"].shape == (6, 2)


def test_no_inclusion_gives_none():
    patch = honeycomb(3, 2)
    patch.cell_type[:] = CellType.PASSIVE
    assert inclusion_traces([patch.frame(0.0)]) is None
