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


# ----------------------------------------------------------- aggregates across scenarios
# The rliable method (Agarwal et al. 2021, "Deep RL at the Edge of the Statistical Precipice"):
# the interquartile mean of all runs' scores, its interval from a stratified bootstrap
# (runs resampled within each scenario, never across), and the probability of improvement.
# Implemented on scipy.stats (trim_mean, bootstrap), not on the rliable package.

def iqm(values) -> float:
    """Interquartile mean: the mean of the middle 50% of the values (25% cut each side)."""
    x = np.asarray(list(values), dtype=float).ravel()
    return float(stats.trim_mean(x, 0.25)) if len(x) else math.nan


@dataclass(frozen=True)
class Aggregate:
    """An aggregate score with its stratified-bootstrap 95% interval."""

    value: float
    low: float
    high: float
    runs: int

    def format(self, fmt: str = "{:.1%}") -> str:
        if not math.isfinite(self.value):
            return "n/a"
        if not math.isfinite(self.low):
            return fmt.format(self.value)
        return f"{fmt.format(self.value)} [{fmt.format(self.low)}, {fmt.format(self.high)}]"


def _bootstrap(samples: list[np.ndarray], statistic, value: float, runs: int,
               confidence: float, n_resamples: int, seed: int) -> Aggregate:
    """Percentile interval of ``statistic(*samples)`` with each sample resampled on its own
    (stratified); no interval when every sample has a single value."""
    if all(len(s) < 2 for s in samples):
        return Aggregate(value, math.nan, math.nan, runs)
    import warnings

    with warnings.catch_warnings():  # (a degenerate sample: every resample the same)
        warnings.simplefilter("ignore")
        res = stats.bootstrap(samples, statistic, n_resamples=n_resamples, paired=False,
                              vectorized=False, confidence_level=confidence,
                              method="percentile", rng=np.random.default_rng(seed))
    low, high = res.confidence_interval
    low = value if not math.isfinite(low) else float(low)
    high = value if not math.isfinite(high) else float(high)
    return Aggregate(value, low, high, runs)


def iqm_ci(scores_by_scenario: list, confidence: float = 0.95, n_resamples: int = 2000,
           seed: int = 0) -> Aggregate:
    """The IQM of every run's score (one array of seeds per scenario), with a stratified
    bootstrap interval."""
    samples = [np.asarray(s, dtype=float) for s in scores_by_scenario if len(s)]
    if not samples:
        return Aggregate(math.nan, math.nan, math.nan, 0)
    value = iqm(np.concatenate(samples))
    return _bootstrap(samples, lambda *s: iqm(np.concatenate(s)), value,
                      sum(len(s) for s in samples), confidence, n_resamples, seed)


def probability_of_improvement(x_by_scenario: list, y_by_scenario: list,
                               confidence: float = 0.95, n_resamples: int = 2000,
                               seed: int = 0) -> Aggregate:
    """P(X > Y): the chance that a run of X scores above a run of Y in the same scenario
    (ties count half: the Mann-Whitney U statistic over m * n), averaged over the scenarios;
    with a stratified bootstrap interval (X's and Y's runs resampled within each scenario)."""
    pairs = [(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
             for x, y in zip(x_by_scenario, y_by_scenario, strict=True) if len(x) and len(y)]
    if not pairs:
        return Aggregate(math.nan, math.nan, math.nan, 0)

    def p(*s):
        k = len(s) // 2
        return float(np.mean([_p_greater(a, b) for a, b in zip(s[:k], s[k:], strict=True)]))

    samples = [a for a, _ in pairs] + [b for _, b in pairs]
    return _bootstrap(samples, p, p(*samples), sum(len(a) for a, _ in pairs), confidence,
                      n_resamples, seed)


def _p_greater(a: np.ndarray, b: np.ndarray) -> float:
    diff = a[:, None] - b[None, :]
    return float(((diff > 0) + 0.5 * (diff == 0)).mean())
