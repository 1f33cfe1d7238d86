"""``t1taichi.analysis.stats``: proportions and means with intervals over runs."""

import math

import numpy as np
import pytest

from t1taichi.analysis.stats import bootstrap_ci, finite_mean, mean_ci, proportion, wilson_interval


def test_wilson_interval():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    lo, hi = wilson_interval(16, 32)
    assert lo < 0.5 < hi and math.isclose(0.5 - lo, hi - 0.5)
    lo, hi = wilson_interval(0, 4)
    assert lo == 0.0 and 0.45 < hi < 0.5   # 0.490 at 95 %
    with pytest.raises(ValueError):
        wilson_interval(1, 2, confidence=1.0)


def test_proportion_and_means_leave_out_what_is_missing():
    assert proportion(1, 4) == 0.25 and math.isnan(proportion(0, 0))
    assert finite_mean([1.0, math.nan, 3.0]) == 2.0 and math.isnan(finite_mean([math.nan]))
    assert mean_ci([]) == pytest.approx((math.nan,) * 3 + (0,), nan_ok=True)
    assert mean_ci([math.nan, 2.5]) == (2.5, 2.5, 2.5, 1)
    m, lo, hi, n = mean_ci([1.0, 2.0, 3.0, 4.0, math.nan], n_resamples=200, seed=3)
    assert (m, n) == (2.5, 4) and lo < m < hi
    assert mean_ci([1.0, 2.0, 3.0, 4.0], n_resamples=200, seed=3)[1:3] == (lo, hi)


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
