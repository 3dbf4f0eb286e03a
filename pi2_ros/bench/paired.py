"""Side-by-side timing comparisons on a noisy machine: ratios of paired runs with bootstrap intervals.

On this 2-core VM the speed of identical runs drifts by 10-30 % within minutes, so a benchmark that compares
two variants (with and without a bag, over ROS and in-process) runs them in pairs, one right after the
other, alternating which goes first (ABBA), and reports:

- :func:`paired_ratio` -- the geometric mean over pairs of (variant / baseline): with the order alternating,
  a linear drift and a "second run of a pair is slower" effect both cancel in the mean of the log ratios
  (they do not in a median, which picks one of the two orders' clusters);
- :func:`pooled_ratio` -- the median of every update of the variant over the median of every update of the
  baseline, pooled over all pairs;

and :func:`median_interval` for a figure that is a difference, not a ratio (it may be negative); each with
a 90 % bootstrap interval that resamples whole pairs (a pair's updates share the machine's state),
drawn from a seeded generator so the same figures give the same interval.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

#: bootstrap resamples per interval
RESAMPLES = 4000


def _interval(n: int, estimate: Callable[[np.ndarray], float], seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    boot = np.array([estimate(rng.integers(0, n, n)) for _ in range(RESAMPLES)])
    return {"ratio": float(estimate(np.arange(n))), "low_90": float(np.percentile(boot, 5)),
            "high_90": float(np.percentile(boot, 95)), "pairs": n}


def paired_ratio(variant: Sequence[float], baseline: Sequence[float], seed: int = 0) -> dict[str, float]:
    """Geometric mean of ``variant[i] / baseline[i]`` over pairs i, with a 90 % bootstrap interval.

    Args:
        variant, baseline: one figure per pair (e.g. a run's median update time [s]), same length >= 1,
            all > 0.
    Returns:
        ``{"ratio", "low_90", "high_90", "pairs"}``; ratio 1.03 = the variant is 3 % slower.
    """
    a, b = np.asarray(variant, dtype=float), np.asarray(baseline, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0:
        raise ValueError(f"need two equally long, non-empty series, got {a.shape} and {b.shape}")
    if np.any(a <= 0) or np.any(b <= 0):
        raise ValueError("paired times must be > 0")
    logs = np.log(a / b)
    return _interval(logs.size, lambda idx: float(np.exp(logs[idx].mean())), seed)


def pooled_ratio(variant: Sequence[Sequence[float]], baseline: Sequence[Sequence[float]],
                 seed: int = 0) -> dict[str, float]:
    """Median of every value of the variant's pairs over the median of every value of the baseline's, with
    a 90 % bootstrap interval that resamples whole pairs.

    Args:
        variant, baseline: per pair, the times of its updates [s] (any lengths), one entry per pair each.
    """
    if len(variant) != len(baseline) or not variant:
        raise ValueError(f"need as many pairs on both sides (>= 1), got {len(variant)} and {len(baseline)}")
    a = [np.asarray(v, dtype=float) for v in variant]
    b = [np.asarray(v, dtype=float) for v in baseline]

    def estimate(idx: np.ndarray) -> float:
        num = np.median(np.concatenate([a[i] for i in idx]))
        return float(num / np.median(np.concatenate([b[i] for i in idx])))

    return _interval(len(a), estimate, seed)


def median_interval(values: Sequence[float], seed: int = 0) -> dict[str, float]:
    """The median of one figure per repeat, with a 90 % bootstrap interval over repeats.

    Returns ``{"median", "low_90", "high_90", "repeats"}``.
    """
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError(f"need a non-empty series of finite values, got {x!r}")
    out = _interval(x.size, lambda idx: float(np.median(x[idx])), seed)
    return {"median": out["ratio"], "low_90": out["low_90"], "high_90": out["high_90"], "repeats": x.size}

