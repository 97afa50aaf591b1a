"""Confidence intervals of evaluation metrics, from scipy.

Rates (success, falls) get the Wilson score interval of ``scipy.stats.binomtest``: a bootstrap of
20 successes in 20 episodes resamples only successes and reports [1, 1], while Wilson's interval
says what 20 of 20 can and cannot rule out ([0.84, 1]). Means of continuous metrics (height
climbed, least measured S_mu, energy) get the BCa bootstrap of ``scipy.stats.bootstrap``,
seeded, so a table is reproducible.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95
"""Confidence level of every interval."""


@dataclass(frozen=True)
class Interval:
    """A point estimate with its 95 % confidence interval."""

    value: float
    low: float
    high: float

    def __str__(self) -> str:
        return f"{self.value:.3g} [{self.low:.3g}, {self.high:.3g}]"

    def overlaps(self, other: Interval) -> bool:
        return self.low <= other.high and other.low <= self.high


def rate_interval(count: int, total: int) -> Interval:
    """``count`` of ``total`` as a rate with its Wilson score interval."""
    if total < 1:
        return Interval(math.nan, math.nan, math.nan)
    ci = stats.binomtest(int(count), int(total)).proportion_ci(confidence_level=LEVEL, method="wilson")
    return Interval(count / total, float(ci.low), float(ci.high))


def mean_interval(values: Sequence[float], seed: int = 0) -> Interval:
    """The mean of ``values`` (NaNs dropped) with its BCa bootstrap interval (9,999 resamples)."""
    data = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    if data.size == 0:
        return Interval(math.nan, math.nan, math.nan)
    mean = float(data.mean())
    if data.size == 1 or np.ptp(data) == 0:   # nothing to resample: the interval is the value
        return Interval(mean, mean, mean)
    for method in ("BCa", "percentile"):   # BCa fails on a nearly degenerate sample
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = stats.bootstrap((data,), np.mean, confidence_level=LEVEL, n_resamples=9_999,
                                     method=method, random_state=np.random.default_rng(seed))
        low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
        if math.isfinite(low) and math.isfinite(high):
            break
    return Interval(mean, low, high)
