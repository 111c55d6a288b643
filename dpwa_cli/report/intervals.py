"""How sure each number is: 95 % bootstrap intervals of means over seeds, the probability of
improvement P(A > B) with its interval, and the frames a mean curve first reaches a success level.

Definitions (docs/reference.md, "Uncertainty and sample efficiency"): the interval of a mean is
scipy's percentile bootstrap over the seeds; P(A > B) is the probability of improvement of
Agarwal et al. (2021) as rliable defines it, the share of (seed of A, seed of B) pairs where A is
higher, ties counting one half, its interval their stratified bootstrap (A's and B's seeds
resampled independently). Every bootstrap draws from a generator seeded with :data:`SEED`, so
the report is the same bytes each time it is made.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats as _scipy_stats

CONFIDENCE = 0.95
RESAMPLES = 10_000
SEED = 0
NOT_REACHED = "not reached"


def _bootstrap(samples: tuple[np.ndarray, ...], statistic) -> tuple[float, float]:
    result = _scipy_stats.bootstrap(samples, statistic, n_resamples=RESAMPLES,
                                    confidence_level=CONFIDENCE, method="percentile",
                                    vectorized=True, paired=False,
                                    rng=np.random.default_rng(SEED))
    low, high = result.confidence_interval
    return float(low), float(high)


def _clean(values: Sequence[float]) -> np.ndarray:
    return np.array([float(v) for v in values if v is not None and not math.isnan(float(v))],
                    dtype=np.float64)


def mean_interval(values: Sequence[float]) -> tuple[float, float] | None:
    """The 95 % percentile-bootstrap interval of the mean of ``values`` (None below two)."""
    x = _clean(values)
    if len(x) < 2:
        return None
    return _bootstrap((x,), lambda s, axis=-1: np.mean(s, axis=axis))


def _improvement(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    x = np.moveaxis(np.asarray(x), axis, -1)[..., :, None]
    y = np.moveaxis(np.asarray(y), axis, -1)[..., None, :]
    return ((x > y) + 0.5 * (x == y)).mean(axis=(-2, -1))


def prob_improvement(a: Sequence[float], b: Sequence[float]) -> float | None:
    """P(A > B): the share of (a, b) pairs with a > b, ties one half (None if either is empty)."""
    x, y = _clean(a), _clean(b)
    if not len(x) or not len(y):
        return None
    return float(_improvement(x, y))


def prob_improvement_interval(a: Sequence[float], b: Sequence[float]
                              ) -> tuple[float, float] | None:
    """The 95 % stratified-bootstrap interval of P(A > B) (None below two seeds on a side)."""
    x, y = _clean(a), _clean(b)
    if len(x) < 2 or len(y) < 2:
        return None
    return _bootstrap((x, y), _improvement)


def interval_text(interval: tuple[float, float] | None, digits: int = 3) -> str:
    """``"[0.700, 0.731]"``, or "—" without an interval."""
    if interval is None:
        return "—"
    return f"[{interval[0]:.{digits}f}, {interval[1]:.{digits}f}]"


def entry_interval(entry: Mapping[str, Any] | None, key: str) -> tuple[float, float] | None:
    """The interval of an eval file's mean of ``key`` over its seeds (``per_seed``)."""
    per_seed = (entry or {}).get("per_seed")
    if not isinstance(per_seed, Mapping):
        return None
    values = [m.get(key) for m in per_seed.values() if isinstance(m, Mapping)]
    return mean_interval([v for v in values
                          if isinstance(v, int | float) and not isinstance(v, bool)])


def first_reach(curve, level: float, column: str = "success_mean") -> int | None:
    """The first frame of a mean curve (a frame-sorted table with ``frames`` and ``column``) at
    which the value reaches ``level``; None when it never does."""
    if curve is None or column not in getattr(curve, "columns", ()):
        return None
    for frames, v in zip(curve["frames"], curve[column], strict=True):
        if v == v and v >= level:
            return int(frames)
    return None


def reach_text(frames: int | None) -> str:
    """``"12.5k"`` frames, or "not reached"."""
    if frames is None:
        return NOT_REACHED
    return f"{frames / 1000:g}k" if frames >= 1000 else str(frames)


# --------------------------------------------------------------------- the tables' extra columns
#: (eval key, label, digits) of the means Table 1 and the PPO table give intervals for
FAMILY_MEANS = (("success", "success", 3), ("turns", "avg turns", 2),
                ("system_actions", "system actions", 2))
#: ... and the transfer table
TRANSFER_MEANS = (("success", "success", 3), ("complete", "complete", 3),
                  ("book_rate", "book rate", 3), ("turns", "avg turns", 2))
REACH_LEVELS = (0.5, 0.8)
REACH_HEADER = [f"frames to {level} success (mean curve)" for level in REACH_LEVELS]
INTERVAL_NOTE = ("*95 % CI*: the percentile-bootstrap interval of the mean over seeds (10,000 "
                 "resamples, seeded; \"—\" for a single seed); *frames to 0.5 / 0.8 success*: "
                 "the first evaluation frame at which the pair's mean learning curve reaches "
                 f"that success (\"{NOT_REACHED}\" within its budget; \"—\" without a curve). "
                 "docs/reference.md defines both.")


def interval_header(means: Sequence[tuple[str, str, int]]) -> list[str]:
    return [f"{label} 95 % CI (seeds)" for _, label, _ in means]


def interval_cells(entry: Mapping[str, Any] | None, means: Sequence[tuple[str, str, int]],
                   missing: str) -> list[str]:
    """One interval per mean of ``means``; ``missing`` for a pair not evaluated."""
    if entry is None:
        return [missing] * len(means)
    return [interval_text(entry_interval(entry, key), digits) for key, _, digits in means]


def reach_of(curves: Mapping[str, Any]) -> dict[str, tuple[int | None, ...]]:
    """pair -> the first frame its mean curve reaches each of :data:`REACH_LEVELS`."""
    return {pair: tuple(first_reach(curve, level) for level in REACH_LEVELS)
            for pair, curve in curves.items()}


def reach_cells(pair: str, entry: Mapping[str, Any] | None,
                reach: Mapping[str, tuple[int | None, ...]], missing: str) -> list[str]:
    """The frames-to-success cells of one row: "—" for a pair without a curve."""
    if entry is None:
        return [missing] * len(REACH_LEVELS)
    if pair not in reach:
        return ["—"] * len(REACH_LEVELS)
    return [reach_text(f) for f in reach[pair]]
