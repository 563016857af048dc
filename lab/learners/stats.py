"""The statistics of the claims: rank tests and bootstrap intervals over seeds.

Every claim compares per-seed numbers (episodes to a level, a final return) between two
methods. Independent runs: one-sided Mann-Whitney U; runs paired by seed on the same
problem instance and samples (the gradient-angle study): one-sided Wilcoxon signed-rank.
Spreads are bootstrap percentile intervals (10 000 resamples, fixed seed).
"""
from __future__ import annotations

import numpy as np

__all__ = ["mann_whitney", "wilcoxon_greater", "bootstrap_ci", "median_iqr", "fmt_spread", "binomial_at_least"]


def mann_whitney(a, b, alternative: str) -> float:
    """p-value of the one-sided Mann-Whitney U test that ``a`` is stochastically
    ``"greater"``/``"less"`` than ``b`` (NaN entries, e.g. 'never reached', must be
    replaced by the caller with a value beyond the budget)."""
    from scipy.stats import mannwhitneyu

    return float(mannwhitneyu(np.asarray(a, float), np.asarray(b, float), alternative=alternative).pvalue)


def wilcoxon_greater(d) -> float:
    """p-value of the one-sided Wilcoxon signed-rank test that the paired differences d
    have a median > 0 (zeros dropped)."""
    from scipy.stats import wilcoxon

    d = np.asarray(d, float)
    d = d[d != 0]
    if d.size == 0:
        return 1.0
    return float(wilcoxon(d, alternative="greater").pvalue)


def bootstrap_ci(x, stat=np.median, *, level: float = 0.95, n: int = 10_000, seed: int = 0):
    """(stat(x), low, high): percentile bootstrap interval of ``stat`` over the entries of x."""
    x = np.asarray(x, float)
    rng = np.random.default_rng(seed)
    boots = stat(x[rng.integers(0, len(x), (n, len(x)))], axis=1)
    a = (1 - level) / 2
    return float(stat(x)), float(np.quantile(boots, a)), float(np.quantile(boots, 1 - a))


def median_iqr(x):
    x = np.asarray(x, float)
    return float(np.median(x)), float(np.percentile(x, 25)), float(np.percentile(x, 75))


def fmt_spread(x, fmt: str = "{:.3g}") -> str:
    """``median [p25, p75] (n = N)`` of x."""
    m, lo, hi = median_iqr(x)
    return f"{fmt.format(m)} [{fmt.format(lo)}, {fmt.format(hi)}] (n = {len(x)})"


def binomial_at_least(k: int, n: int, p0: float) -> float:
    """p-value that a success rate exceeds p0 given k of n successes (one-sided exact)."""
    from scipy.stats import binomtest

    return float(binomtest(k, n, p0, alternative="greater").pvalue)
