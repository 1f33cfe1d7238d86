"""Statistics over an ensemble of runs: proportions and means with confidence intervals.

The reproduction tables (:func:`t1taichi.sweep.aggregate.aggregate`, paper §S1.4) give a
probability with its Wilson score interval (:func:`wilson_interval`) and a mean with a
percentile-bootstrap interval (:func:`mean_ci`, over :func:`bootstrap_ci`).  Missing values
are NaN and are left out.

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
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

__all__ = ["BootstrapCI", "bootstrap_ci", "finite_mean", "mean_ci", "proportion",
           "wilson_interval"]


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
        Of :func:`bootstrap_ci` (paper §S1.4: 10³, 95 %).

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


@dataclass(frozen=True)
class BootstrapCI:
    """An ensemble statistic with a percentile-bootstrap confidence interval.

    Attributes
    ----------
    value, low, high : float or ndarray
        The statistic of the samples and the interval's bounds.
    confidence : float
    n_samples, n_resamples : int
    """

    value: np.ndarray
    low: np.ndarray
    high: np.ndarray
    confidence: float
    n_samples: int
    n_resamples: int


def bootstrap_ci(samples, *, statistic: Callable = np.nanmean, n_resamples: int = 1000,
                 confidence: float = 0.95, seed: int = 0) -> BootstrapCI:
    """Percentile-bootstrap confidence interval of an ensemble statistic (paper §S1.4: 95 %,
    10³ resamples).

    Parameters
    ----------
    samples : (n, ...) float64
        One row per ensemble member (a number or a whole time trace each).
    statistic : callable
        ``statistic(array, axis=0)``; NaN-ignoring mean by default (members without a value,
        e.g. no central T1, are NaN).
    n_resamples : int
    confidence : float
        In (0, 1).
    seed : int
        Seed of ``numpy.random.default_rng``: the same seed gives the same interval.

    Returns
    -------
    BootstrapCI

    Examples
    --------
    >>> ci = bootstrap_ci([1.0, 2.0, 3.0, 4.0], seed=1)
    >>> float(ci.value), bool(ci.low < 2.5 < ci.high)
    (2.5, True)
    """
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim == 0 or len(x) < 1:
        raise ValueError("bootstrap_ci needs at least one sample")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    rng = np.random.default_rng(seed)
    n = len(x)
    idx = rng.integers(0, n, size=(n_resamples, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # an all-NaN resample gives NaN
        boot = np.stack([statistic(x[i], axis=0) for i in idx])
        value = statistic(x, axis=0)
        alpha = 0.5 * (1.0 - confidence)
        low, high = np.nanquantile(boot, [alpha, 1.0 - alpha], axis=0)
    return BootstrapCI(np.asarray(value)[()], np.asarray(low)[()], np.asarray(high)[()],
                       float(confidence), int(n), int(n_resamples))
