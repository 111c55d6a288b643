"""Flags a results row earns from its learning curve: the mean over seeds of the evaluation
success (``reports/curves/<pair>.tsv``: frames, success_mean, success_std, seeds).

* **collapsed**: the final value is at least :data:`COLLAPSE_DROP` below the curve's peak;
* **still rising**: the least-squares slope over the last :data:`TAIL` of the budget is above
  :data:`RISING_PER_10K` success per 10k frames;
* **no gain**: the peak minus the starting value (frame 0) is within two standard errors of
  their difference (each point's std / √seeds), so training did not measurably improve on where
  it started;
* **diverged** (DQN family): at the curve's last evaluation the mean over seeds of max_a Q, on
  the agent's own states or on the expert memory's (columns ``q_own_mean``, ``q_expert_mean``),
  exceeds :data:`RETURN_BOUND`, the largest return a dialogue can earn (docs/reference.md
  "Q-value bound"): no policy's value can be that high, so the estimates have run away. The
  last evaluation, not any: early in training Q overshoots the bound for a while and comes back
  (the max over noisy estimates), which is not a divergence.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import pandas as pd

COLLAPSE_DROP = 0.1
TAIL = 0.2
RISING_PER_10K = 0.01
COLLAPSED, STILL_RISING, NO_GAIN = "collapsed", "still rising", "no gain"
DIVERGED = "diverged"
#: the largest return of a dialogue under r_Human (+2T = +80 for a success at the first system
#: action) and under r_Human + log D (log D ≤ 0); with γ ≤ 1 it bounds every true Q-value
RETURN_BOUND = 80.0
#: the aggregated curves' columns of mean max_a Q (agents/dqn.py q_diagnostics)
Q_COLUMNS = ("q_own_mean", "q_expert_mean")

NOTE = (f"*flag* (from the mean curve, `reports/curves/`): **{COLLAPSED}**: the final value is "
        f"at least {COLLAPSE_DROP} below the curve's peak (the table's best-checkpoint number is "
        f"then a mid-training peak); **{STILL_RISING}**: over the last {TAIL:.0%} of the budget "
        f"the least-squares slope exceeds {RISING_PER_10K} success per 10k frames; "
        f"**{NO_GAIN}**: peak − start is within two standard errors of the difference (each "
        f"point's std / √seeds); **{DIVERGED}**: at the last evaluation the mean over seeds "
        f"of max_a Q on the agent's own or the expert memory's states exceeds {RETURN_BOUND:g}, the "
        "largest return a dialogue can earn (docs/reference.md), so the Q-values ran away.")


def _slope(xs: Sequence[float], ys: Sequence[float]) -> float | None:
    if len(xs) < 2:
        return None
    mx, my = math.fsum(xs) / len(xs), math.fsum(ys) / len(ys)
    sxx = math.fsum((x - mx) ** 2 for x in xs)
    return math.fsum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx if sxx else None


def curve_flags(rows: Sequence[Mapping[str, float]]) -> list[str]:
    """The flags of one mean curve, given as rows with ``frames``, ``success_mean``,
    ``success_std`` and ``seeds``, in frame order."""
    rows = [r for r in rows if r.get("success_mean") is not None
            and not math.isnan(float(r["success_mean"]))]
    if len(rows) < 2:
        return []
    frames = [float(r["frames"]) for r in rows]
    mean = [float(r["success_mean"]) for r in rows]
    flags = []
    peak = max(range(len(rows)), key=lambda i: mean[i])
    if mean[peak] - mean[-1] >= COLLAPSE_DROP - 1e-12:
        flags.append(COLLAPSED)
    start = frames[-1] - TAIL * (frames[-1] - frames[0])
    tail = [i for i, f in enumerate(frames) if f >= start]
    slope = _slope([frames[i] for i in tail], [mean[i] for i in tail])
    if slope is not None and slope * 10_000 > RISING_PER_10K:
        flags.append(STILL_RISING)

    def se(i: int) -> float:
        std, n = rows[i].get("success_std"), rows[i].get("seeds")
        if std is None or not n or math.isnan(float(std)):
            return 0.0
        return float(std) / math.sqrt(float(n))

    if frames[0] == 0 and mean[peak] - mean[0] <= 2 * math.hypot(se(peak), se(0)):
        flags.append(NO_GAIN)
    if (top := final_q(rows)) is not None and top > RETURN_BOUND:
        flags.append(DIVERGED)
    return flags


def final_q(rows: Sequence[Mapping[str, float]]) -> float | None:
    """The larger mean max_a Q (own or expert states) of the last of a curve's rows that has
    one, None without any."""
    for r in reversed(rows):
        values = [float(r[c]) for c in Q_COLUMNS
                  if r.get(c) is not None and not math.isnan(float(r[c]))]
        if values:
            return max(values)
    return None


def flags_of(curves: Mapping[str, pd.DataFrame]) -> dict[str, str]:
    """pair -> its flags joined by ", " for the report's aggregated curves (pandas frames);
    pairs without a flag are left out."""
    out = {}
    for pair, curve in curves.items():
        if flags := curve_flags(curve.to_dict("records")):
            out[pair] = ", ".join(flags)
    return out
