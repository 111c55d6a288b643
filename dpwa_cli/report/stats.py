"""Small statistics for the report: Welch's t-test (one-sided, scipy) and correlations.

The t-test is scipy's (``scipy.stats.ttest_ind`` with unequal variances), which replaced a
hand-written regularized incomplete beta; ``tests/test_claims.py`` checks that its p-values agree
with the old ones to 1e-6 on the samples in ``tests/fixtures/welch_before.json``. The intervals
(bootstrap, probability of improvement) are in :mod:`dpwa_cli.report.intervals`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

from scipy import stats as _scipy_stats


@dataclass(frozen=True)
class Welch:
    """Welch's unequal-variance t-test of H1: mean(a) > mean(b) (``p_greater``) and of
    H1: mean(a) < mean(b) (``p_less``)."""

    mean_a: float
    mean_b: float
    n_a: int
    n_b: int
    t: float
    df: float
    p_greater: float
    p_less: float

    @property
    def diff(self) -> float:
        return self.mean_a - self.mean_b


def _mean_var(xs: Sequence[float]) -> tuple[float, float]:
    m = math.fsum(xs) / len(xs)
    return m, math.fsum((x - m) ** 2 for x in xs) / (len(xs) - 1)


def welch(a: Sequence[float], b: Sequence[float]) -> Welch:
    """Welch's t-test on two samples of at least two values each.

    Sample variances (n - 1), t = (mean a - mean b) / sqrt(var a / n_a + var b / n_b) and the
    Welch–Satterthwaite degrees of freedom, as scipy computes them. When both samples are
    constant the standard error is 0 (scipy returns NaN): the test is then decided by the sign
    of the difference (p 0 or 1; 0.5 for a tie), with df n_a + n_b - 2.
    """
    if len(a) < 2 or len(b) < 2:
        raise ValueError(f"welch: needs at least two values per sample, got {len(a)} and {len(b)}")
    (ma, va), (mb, vb) = _mean_var(a), _mean_var(b)
    sa, sb = va / len(a), vb / len(b)
    se2 = sa + sb
    diff = ma - mb
    if se2 == 0.0:
        t = 0.0 if diff == 0 else math.copysign(math.inf, diff)
        df = float(len(a) + len(b) - 2)
        p = 0.5 if diff == 0 else (0.0 if diff > 0 else 1.0)
        return Welch(ma, mb, len(a), len(b), t, df, p, 1.0 - p)
    with warnings.catch_warnings():  # nearly equal values: scipy warns of precision loss
        warnings.simplefilter("ignore", RuntimeWarning)
        greater = _scipy_stats.ttest_ind(a, b, equal_var=False, alternative="greater")
        less = _scipy_stats.ttest_ind(a, b, equal_var=False, alternative="less")
    return Welch(ma, mb, len(a), len(b), float(greater.statistic), float(greater.df),
                 float(greater.pvalue), float(less.pvalue))


def pearson(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Pearson's r; None for fewer than three pairs or a constant variable."""
    if len(x) != len(y):
        raise ValueError("pearson: x and y differ in length")
    if len(x) < 3:
        return None
    mx, my = math.fsum(x) / len(x), math.fsum(y) / len(y)
    sxy = math.fsum((a - mx) * (b - my) for a, b in zip(x, y, strict=True))
    sxx = math.fsum((a - mx) ** 2 for a in x)
    syy = math.fsum((b - my) ** 2 for b in y)
    if sxx == 0 or syy == 0:
        return None
    return max(-1.0, min(1.0, sxy / math.sqrt(sxx * syy)))


def ranks(xs: Sequence[float]) -> list[float]:
    """1-based ranks, ties sharing their mean rank."""
    order = sorted(range(len(xs)), key=lambda i: xs[i])
    out = [0.0] * len(xs)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and xs[order[j + 1]] == xs[order[i]]:
            j += 1
        for k in range(i, j + 1):
            out[order[k]] = (i + j) / 2.0 + 1.0
        i = j + 1
    return out


def spearman(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Spearman's ρ (Pearson's r of the tie-averaged ranks); None as for :func:`pearson`."""
    if len(x) != len(y):
        raise ValueError("spearman: x and y differ in length")
    return pearson(ranks(x), ranks(y))
