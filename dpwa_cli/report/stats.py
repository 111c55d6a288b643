"""Small statistics for the report: Welch's t-test (one-sided) and correlations, in pure Python.

scipy is not a dependency of dpwa, and a report must come out byte-identical wherever it is
regenerated, so the Student-t distribution is computed here rather than taken from scipy when it
happens to be installed: the survival function through the regularized incomplete beta function
I_x(a, b), evaluated by its continued fraction (modified Lentz), with log-gamma from ``math``.
The tests check it against reference values of ``scipy.stats.t``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

_EPS = 1e-15
_TINY = 1e-300
_MAX_ITER = 500


def _beta_cf(a: float, b: float, x: float) -> float:
    """The continued fraction of I_x(a, b) (converges fast for x < (a + 1) / (a + b + 2))."""
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > _TINY else _TINY)
    h = d
    for m in range(1, _MAX_ITER + 1):
        m2 = 2 * m
        for num in (m * (b - m) * x / ((qam + m2) * (a + m2)),
                    -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > _TINY else _TINY)
            c = 1.0 + num / c
            c = c if abs(c) > _TINY else _TINY
            h *= d * c
        if abs(d * c - 1.0) < _EPS:
            return h
    return h  # not converged within _MAX_ITER: only for extreme a, b far beyond seed counts


def betainc(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b) for a, b > 0 and 0 <= x <= 1."""
    if not (a > 0 and b > 0):
        raise ValueError(f"betainc: a and b must be positive, got {a}, {b}")
    if not 0.0 <= x <= 1.0:
        raise ValueError(f"betainc: x must lie in [0, 1], got {x}")
    if x in (0.0, 1.0):
        return x
    log_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                 + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _beta_cf(a, b, x) / a
    return 1.0 - math.exp(log_front) * _beta_cf(b, a, 1.0 - x) / b


def t_sf(t: float, df: float) -> float:
    """P(T > t) for Student's t with ``df`` (> 0, not necessarily whole) degrees of freedom."""
    if not df > 0:
        raise ValueError(f"t_sf: df must be positive, got {df}")
    if math.isinf(t):
        return 0.0 if t > 0 else 1.0
    tail = 0.5 * betainc(df / 2.0, 0.5, df / (df + t * t))  # P(T > |t|)
    return tail if t >= 0 else 1.0 - tail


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
    Welch–Satterthwaite degrees of freedom. When both samples are constant the standard error is
    0: the test is then decided by the sign of the difference (p 0 or 1; 0.5 for a tie), with df
    n_a + n_b - 2.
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
    t = diff / math.sqrt(se2)
    df = se2 ** 2 / (sa ** 2 / (len(a) - 1) + sb ** 2 / (len(b) - 1))
    p = t_sf(t, df)
    return Welch(ma, mb, len(a), len(b), t, df, p, t_sf(-t, df))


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
