"""``coevo.evaluation.statistics`` on inputs whose answers are known: the rank test
of disjoint samples, Holm's step-down on given p-values, the bootstrap interval's
reproducibility and bounds, and fewer than two values."""

from __future__ import annotations

import numpy as np
import pytest

from coevo.evaluation.statistics import holm, median_interval, rank_test


def test_disjoint_samples_give_the_extreme_u_and_delta():
    low, high = [1.0, 2.0, 3.0], [10.0, 11.0, 12.0, 13.0]
    above = rank_test(high, low)
    assert above["U"] == 12 and above["delta"] == 1.0  # every pair: n1 * n2
    below = rank_test(low, high)
    assert below["U"] == 0 and below["delta"] == -1.0
    assert above["p"] == below["p"] == pytest.approx(2 / 35)  # exact: 2 of the C(7, 3) = 35 orderings


def test_ties_count_half_and_equal_samples_are_not_different():
    t = rank_test([1.0, 2.0], [2.0, 3.0])
    assert t["U"] == 0.5 and t["delta"] == pytest.approx(2 * 0.5 / 4 - 1)
    same = rank_test([0.0, 0.0, 0.0], [0.0, 0.0])
    assert same["U"] == 3 and same["delta"] == 0.0 and same["p"] == 1.0


def test_holm_on_known_p_values():
    # sorted 0.01, 0.02, 0.04, 0.3 -> x4, x3, x2, x1 = 0.04, 0.06, 0.08, 0.3; given order kept
    assert holm([0.04, 0.01, 0.3, 0.02]) == pytest.approx([0.08, 0.04, 0.3, 0.06])
    # the step-down is monotone: a larger p never gets a smaller adjusted p; capped at 1
    assert holm([0.02, 0.021]) == pytest.approx([0.04, 0.04])
    assert holm([0.6, 0.9]) == pytest.approx([1.0, 1.0])
    assert holm([0.03]) == [0.03] and holm([]) == []


def test_the_interval_is_reproducible_and_brackets_the_median():
    x = [4.4, 12.0, 27.9, 60.1, 84.3]
    a = median_interval(x, np.random.default_rng(7))
    assert a == median_interval(x, np.random.default_rng(7))
    low, high = a
    assert min(x) <= low <= np.median(x) <= high <= max(x)
    assert low in x and high in x  # percentile interval of the median of 5: resampled medians are data points
    assert median_interval([3.0, 3.0, 3.0], np.random.default_rng(0)) == (3.0, 3.0)


def test_fewer_than_two_values_give_no_number():
    assert median_interval([5.0], np.random.default_rng(0)) is None
    assert median_interval([], np.random.default_rng(0)) is None
    assert rank_test([5.0], [1.0, 2.0]) is None and rank_test([1.0, 2.0], []) is None
