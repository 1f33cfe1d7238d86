"""``t1taichi.analysis.stats``: proportions and means with intervals over runs."""

import math

import pytest

from t1taichi.analysis.stats import finite_mean, mean_ci, proportion, wilson_interval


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
