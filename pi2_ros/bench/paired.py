"""Paired comparisons: differences of learning results on the same seeds, and ratios of paired timings.

Learning results (``pi2 bench viapoint`` / ``dog``): :func:`mean_interval` gives a mean with its 95 %
Student-t interval; :func:`paired_difference` compares two methods run on the same seeds by the mean of
the per-seed differences, with its 95 % t interval and a bootstrap interval over seeds, and says which is
lower only where the t interval excludes zero ("no difference measured" otherwise).

Timings:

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
from typing import Any

import numpy as np

#: bootstrap resamples per interval
RESAMPLES = 4000

#: Student-t 97.5 % quantiles by degrees of freedom (two-sided 95 % intervals)
_T975 = (12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281, 2.2010, 2.1788,
         2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860, 2.0796, 2.0739, 2.0687, 2.0639,
         2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423)
NO_DIFFERENCE = "no difference measured"


def t975(df: int) -> float:
    """The 97.5 % quantile of Student's t with ``df`` degrees of freedom (table to 30, then the
    Cornish-Fisher expansion around the normal quantile, within 1e-4 there)."""
    if df < 1:
        raise ValueError(f"need at least 1 degree of freedom, got {df}")
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959964
    return z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)


def mean_interval(values: Sequence[float]) -> dict[str, float]:
    """Mean, sample std (ddof = 1) and the 95 % t interval of the mean of ``values`` (n >= 2, finite)."""
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size < 2 or not np.all(np.isfinite(x)):
        raise ValueError(f"need at least two finite values, got {x!r}")
    mean, std = float(x.mean()), float(x.std(ddof=1))
    half = t975(x.size - 1) * std / np.sqrt(x.size)
    return {"mean": mean, "std": std, "low_95": mean - half, "high_95": mean + half, "n": int(x.size)}


def paired_difference(a: Sequence[float], b: Sequence[float], names: tuple[str, str] = ("a", "b"),
                      seed: int = 0) -> dict[str, Any]:
    """Mean of a_i - b_i over paired runs i (the same seed), with its 95 % t interval, a 95 % bootstrap
    interval (resampling pairs, seeded) and the verdict.

    Returns:
        ``{"mean_diff", "low_95", "high_95", "boot_low_95", "boot_high_95", "pairs", "verdict"}``; verdict
        is "<a> lower" / "<b> lower" where the t interval excludes 0, else :data:`NO_DIFFERENCE`.
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or x.size < 2:
        raise ValueError(f"need two equally long series of at least two pairs, got {x.shape}, {y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("paired values must be finite")
    d = x - y
    m = mean_interval(d)
    rng = np.random.default_rng(seed)
    boot = d[rng.integers(0, d.size, (RESAMPLES, d.size))].mean(axis=1)
    if m["low_95"] > 0:
        verdict = f"{names[1]} lower"
    elif m["high_95"] < 0:
        verdict = f"{names[0]} lower"
    else:
        verdict = NO_DIFFERENCE
    return {"mean_diff": m["mean"], "low_95": m["low_95"], "high_95": m["high_95"],
            "boot_low_95": float(np.percentile(boot, 2.5)), "boot_high_95": float(np.percentile(boot, 97.5)),
            "pairs": int(d.size), "verdict": verdict}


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

