"""Interval statistics for study reports and gates: bootstrap means, Wilson rates, paired differences.

All are deterministic: the bootstrap draws from `numpy.random.default_rng(seed)`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile
BOOTSTRAP_RESAMPLES = 2000


@dataclass(frozen=True)
class Estimate:
    """A point value with its 95 % interval over `n` observations (NaN when n = 0)."""

    value: float
    low: float
    high: float
    n: int

    def as_dict(self) -> dict[str, float | int | None]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}


NONE = Estimate(float("nan"), float("nan"), float("nan"), 0)


def bootstrap_mean(values, seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES) -> Estimate:
    """Mean of `values` with the percentile bootstrap 95 % interval.

    The interval is the 2.5 % and 97.5 % quantiles of the means of `resamples`
    resamples of size n drawn with replacement: [q_0.025(x̄*), q_0.975(x̄*)].
    """
    x = np.asarray(values, dtype=float)
    n = len(x)
    if n == 0:
        return NONE
    mean = float(np.mean(x))
    if n == 1 or np.all(x == x[0]):
        return Estimate(mean, mean, mean, n)
    rng = np.random.default_rng(seed)
    means = np.empty(resamples)
    chunk = max(1, 2_000_000 // n)  # resample indices in blocks that fit in memory
    for start in range(0, resamples, chunk):
        stop = min(resamples, start + chunk)
        means[start:stop] = x[rng.integers(0, n, (stop - start, n))].mean(axis=1)
    low, high = np.quantile(means, [0.025, 0.975])
    return Estimate(mean, float(low), float(high), n)


def wilson(successes: int, n: int, z: float = Z95) -> Estimate:
    """Rate k/n with the Wilson score interval.

    centre = (p̂ + z²/2n) / (1 + z²/n), half-width = z √(p̂(1−p̂)/n + z²/4n²) / (1 + z²/n).
    """
    if n == 0:
        return NONE
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return Estimate(p, max(0.0, centre - half), min(1.0, centre + half), n)


def paired_difference(a, b, seed: int = 0) -> Estimate:
    """Mean of the paired differences a_i − b_i (the same draw under two variants), bootstrap interval."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired samples differ in size: {a.shape} against {b.shape}")
    return bootstrap_mean(a - b, seed)
