"""pi2_ros.bench.paired: the ratio statistics the timing benchmarks report."""

from __future__ import annotations

import numpy as np
import pytest

from pi2_ros.bench.paired import paired_ratio, pooled_ratio


def test_paired_ratio_is_the_geometric_mean_and_cancels_an_alternating_order_effect():
    # A variant 3 % slower; the second run of each pair 10 % slower, the order alternating (ABBA).
    true = 1.03
    base, variant = [], []
    for i in range(12):
        second = 1.10
        if i % 2 == 0:  # baseline first
            base.append(1.0), variant.append(true * second)
        else:
            variant.append(true), base.append(second)
    r = paired_ratio(variant, base)
    assert r["ratio"] == pytest.approx(true)
    assert r["pairs"] == 12 and r["low_90"] <= r["ratio"] <= r["high_90"]
    assert paired_ratio(variant[:6], base[:6])["ratio"] == pytest.approx(true)  # any balanced half too


def test_paired_ratio_interval_is_seeded_and_narrows_with_more_pairs():
    rng = np.random.default_rng(1)
    base = rng.uniform(0.8, 1.2, 64)
    variant = base * 1.02 * np.exp(rng.normal(0, 0.1, 64))
    few, many = paired_ratio(variant[:8], base[:8]), paired_ratio(variant, base)
    assert paired_ratio(variant, base) == many  # same figures, same interval
    assert many["high_90"] - many["low_90"] < few["high_90"] - few["low_90"]


def test_pooled_ratio_is_the_ratio_of_pooled_medians():
    a = [[1.0, 2.0, 3.0], [10.0]]
    b = [[1.0], [2.0, 2.0]]
    r = pooled_ratio(a, b)
    assert r["ratio"] == pytest.approx(np.median([1, 2, 3, 10]) / 2.0)
    assert r["low_90"] <= r["high_90"]


@pytest.mark.parametrize(
    ("variant", "baseline", "reason"),
    [([1.0, 2.0], [1.0], "equally long"), ([], [], "non-empty"), ([1.0, 0.0], [1.0, 1.0], "> 0")],
)
def test_paired_ratio_refuses_bad_series(variant, baseline, reason):
    with pytest.raises(ValueError, match=reason):
        paired_ratio(variant, baseline)


def test_pooled_ratio_refuses_unequal_pair_counts():
    with pytest.raises(ValueError, match="as many pairs"):
        pooled_ratio([[1.0]], [[1.0], [2.0]])


def test_median_interval_brackets_the_median_and_refuses_nan():
    from pi2_ros.bench.paired import median_interval

    r = median_interval([1.0, -0.5, 2.0, 0.7, 1.2])
    assert r["median"] == 1.0 and r["repeats"] == 5 and r["low_90"] <= 1.0 <= r["high_90"]
    with pytest.raises(ValueError, match="finite"):
        median_interval([1.0, float("nan")])
