"""The statistics ``coevo compare`` reports per arm of a sweep, as pure functions
of the per-run values (one value per seed): the median with a bootstrap interval
(`median_interval`), a rank test against a reference arm with its effect size
(`rank_test`), and Holm's correction over the arms (`holm`).

The tests are scipy's (``scipy.stats.bootstrap``, ``scipy.stats.mannwhitneyu``);
Holm's step-down is arithmetic on their p-values, written here.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

CONFIDENCE = 0.95
"""The bootstrap interval's confidence level."""
RESAMPLES = 9999
"""The bootstrap's resamples (scipy's default)."""
MIN_SEEDS = 2
"""Fewer finite values than this in an arm: no interval and no test (``n/a``)."""


def median_interval(values: Sequence[float], rng: np.random.Generator) -> tuple[float, float] | None:
    """The percentile bootstrap ``CONFIDENCE`` interval of the median of ``values``
    (``RESAMPLES`` resamples drawn from ``rng``): ``(low, high)``, or None with fewer
    than ``MIN_SEEDS`` values. The same ``rng`` state gives the same interval."""
    import warnings

    from scipy import stats

    x = np.asarray(values, dtype=float)
    if x.size < MIN_SEEDS:
        return None
    with warnings.catch_warnings():  # all values equal: scipy warns, the interval is the value
        warnings.simplefilter("ignore")
        ci = stats.bootstrap((x,), np.median, n_resamples=RESAMPLES, confidence_level=CONFIDENCE,
                             method="percentile", vectorized=True, rng=rng).confidence_interval
    return float(ci.low), float(ci.high)


def rank_test(x: Sequence[float], y: Sequence[float]) -> dict[str, float] | None:
    """Two-sided Mann–Whitney U test of ``x`` against ``y`` (scipy's ``method="auto"``:
    exact without ties and below 8 values per side, else the normal approximation
    with the tie correction). Returns ``U`` (of ``x``: the pairs where ``x`` is larger,
    ties counting half), ``p`` and ``delta``, Cliff's δ = 2U/(n_x n_y) − 1 (the
    rank-biserial correlation): +1 when every ``x`` is above every ``y``, −1 when
    below. None with fewer than ``MIN_SEEDS`` values on either side."""
    from scipy import stats

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.size < MIN_SEEDS or y.size < MIN_SEEDS:
        return None
    r = stats.mannwhitneyu(x, y, alternative="two-sided")
    u = float(r.statistic)
    return {"U": u, "p": float(r.pvalue), "delta": 2.0 * u / (x.size * y.size) - 1.0}


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given: sorted ascending, the
    k-th smallest (k = 0, 1, ...) is multiplied by m − k, made non-decreasing along
    the order and capped at 1. Rejecting where the adjusted p ≤ α controls the
    family-wise error rate at α over the m tests."""
    p = np.asarray(pvalues, dtype=float)
    m = p.size
    order = np.argsort(p, kind="stable")
    adjusted = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    out = np.empty(m)
    out[order] = adjusted
    return [float(v) for v in out]
