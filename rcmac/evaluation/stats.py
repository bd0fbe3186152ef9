"""Results across seeds: mean with a 95% confidence interval (docs/training.md#test-episodes), from ``scipy.stats``.

Across ``n`` seeds the interval is Student's t interval of the mean,
``mean +- t_{0.975, n-1} * s / sqrt(n)``: with the 3-5 seeds a training study affords, a
bootstrap's percentile interval is too narrow (it cannot reach beyond the observed
values). Missing values (``None``/NaN: e.g. no capture, so no steps to capture) are left
out and the number of seeds that had a value is returned beside the interval.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class MeanCI:
    """Mean and 95% interval over ``n`` seeds (of ``total``; the others had no value)."""

    mean: float
    low: float
    high: float
    n: int
    total: int

    def format(self, fmt: str = "{:.2f}") -> str:
        if self.n == 0:
            return "n/a"
        text = fmt.format(self.mean)
        if self.n >= 2:
            text += f" [{fmt.format(self.low)}, {fmt.format(self.high)}]"
        if self.n < self.total:
            text += f" ({self.n}/{self.total} seeds)"
        return text


def mean_ci(values: Iterable[float | None], confidence: float = 0.95,
            bounds: tuple[float, float] | None = None) -> MeanCI:
    """The mean of ``values`` with its t interval; ``None``/NaN entries are skipped.

    ``bounds``: the quantity's range (``(0, 1)`` for a rate); the interval is cut to it (with
    3 seeds a t interval of a rate easily reaches below 0 or above 1).
    """
    raw = list(values)
    x = np.array([v for v in raw if v is not None and not math.isnan(float(v))], dtype=float)
    n = len(x)
    if n == 0:
        return MeanCI(math.nan, math.nan, math.nan, 0, len(raw))
    mean = float(x.mean())
    if n == 1 or float(x.std()) == 0.0:
        return MeanCI(mean, mean if n > 1 else math.nan, mean if n > 1 else math.nan, n,
                      len(raw))
    low, high = stats.t.interval(confidence, df=n - 1, loc=mean, scale=stats.sem(x))
    if bounds is not None:
        low, high = max(float(low), bounds[0]), min(float(high), bounds[1])
    return MeanCI(mean, float(low), float(high), n, len(raw))


def band(curves: list[np.ndarray], confidence: float = 0.95,
         bounds: tuple[float, float] | None = None
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pointwise mean and t interval of equally long curves (one per seed), cut to
    ``bounds`` if given."""
    y = np.stack(curves)
    mean = y.mean(0)
    if len(curves) < 2:
        return mean, mean, mean
    sem = stats.sem(y, axis=0)
    half = sem * stats.t.ppf(0.5 + confidence / 2, df=len(curves) - 1)
    half = np.nan_to_num(half)
    lo, hi = mean - half, mean + half
    if bounds is not None:
        lo, hi = np.clip(lo, *bounds), np.clip(hi, *bounds)
    return mean, lo, hi


def json_safe(obj):
    """``obj`` with NaN and inf as None (null): strict JSON has neither."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj
