"""Statistics over an ensemble of runs: proportions and means with confidence intervals.

The reproduction tables (:func:`t1taichi.sweep.aggregate.aggregate`, paper §S1.4) give a
probability with its Wilson score interval (:func:`wilson_interval`) and a mean with a
percentile-bootstrap interval (:func:`mean_ci`, over
:func:`t1taichi.analysis.polarity.bootstrap_ci`).  Missing values are NaN and are left out.

Examples
--------
>>> lo, hi = wilson_interval(4, 4)
>>> round(lo, 3), hi
(0.51, 1.0)
>>> mean_ci([1.0, float("nan"), 3.0], n_resamples=100)[::3]
(2.0, 2)
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from t1taichi.analysis.polarity import bootstrap_ci

__all__ = ["finite_mean", "mean_ci", "proportion", "wilson_interval"]


def proportion(k: int, n: int) -> float:
    """k/n, or NaN when there are no trials (n = 0)."""
    return k / n if n else math.nan


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n.

    Parameters
    ----------
    k, n : int
        Successes and trials (n ≥ 0; with n = 0 the interval is (NaN, NaN)).
    confidence : float
        In (0, 1).

    Returns
    -------
    (float, float)
        Lower and upper end, in [0, 1].

    Raises
    ------
    ValueError
        If ``confidence`` is not in (0, 1).
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    if n <= 0:
        return math.nan, math.nan
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + 0.5 * confidence))
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _finite(values: Iterable[float]) -> np.ndarray:
    return np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64)


def finite_mean(values: Iterable[float]) -> float:
    """Mean of the finite values; NaN when there are none."""
    x = _finite(values)
    return float(np.mean(x)) if len(x) else math.nan


def mean_ci(values: Iterable[float], n_resamples: int = 1000, seed: int = 0,
            confidence: float = 0.95) -> tuple[float, float, float, int]:
    """Mean of the finite values with a percentile-bootstrap interval.

    Parameters
    ----------
    values : iterable of float
        One per run; NaN (no value, e.g. no central T1) is left out.
    n_resamples, seed, confidence
        Of :func:`t1taichi.analysis.polarity.bootstrap_ci` (paper §S1.4: 10³, 95 %).

    Returns
    -------
    (mean, low, high, n)
        ``n`` finite values; all NaN with n = 0, and low = high = mean with n = 1.
    """
    x = _finite(values)
    if len(x) == 0:
        return math.nan, math.nan, math.nan, 0
    if len(x) == 1:
        return float(x[0]), float(x[0]), float(x[0]), 1
    ci = bootstrap_ci(x, n_resamples=n_resamples, confidence=confidence, seed=seed)
    return float(ci.value), float(ci.low), float(ci.high), len(x)
