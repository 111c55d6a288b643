"""Does the reward model's mean D track success? Its correlation over learning-curve evaluations.

Every learning-curve evaluation of every seed of a pair logs ``success`` and ``reward_monitor``
(the mean D of the ``train.monitor_reward`` model on that evaluation's dialogues). A reward that
measures dialogue quality should rise with success; the report gives Pearson's r and Spearman's
ρ over all of a pair's evaluations (every seed's rows pooled), a check of the reward on policies
it was never trained on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import pandas as pd

from dpwa_cli.layout import SEED_DIR_NAME
from dpwa_cli.report.stats import pearson, spearman
from dpwa_cli.report.tables import NA, display_name, markdown_table, number


def monitor_correlations(seed_curves: Mapping[str, Mapping[int, pd.DataFrame]]
                         ) -> dict[str, dict[str, float | int | None]]:
    """pair -> {evaluations, seeds, pearson, spearman} for pairs whose curves log the monitor."""
    out = {}
    for pair, curves in seed_curves.items():
        d, s, seeds = [], [], 0
        for curve in curves.values():
            if "reward_monitor" not in curve.columns or "success" not in curve.columns:
                continue
            rows = curve[["reward_monitor", "success"]].dropna()
            if len(rows):
                seeds += 1
                d += rows["reward_monitor"].astype(float).tolist()
                s += rows["success"].astype(float).tolist()
        if d:
            out[pair] = {"evaluations": len(d), "seeds": seeds, "pearson": pearson(d, s),
                         "spearman": spearman(d, s)}
    return out


def monitor_section(correlations: Mapping[str, Mapping], model: str) -> str:
    title = "Reward model's mean D vs success over the learning curves"
    if not correlations:
        return (f"## {title}\n\nnot run: no learning curve with a `reward_monitor` column "
                f"(`{SEED_DIR_NAME}/curve.tsv`) yet.\n")
    header = ["agent", "pair", "evaluations", "seeds", "Pearson r", "Spearman ρ"]
    from dpwa_cli.report.worlds import row_order

    rows = [[display_name(p), f"`{p}`", str(correlations[p]["evaluations"]),
             str(correlations[p]["seeds"]), _r(correlations[p]["pearson"]),
             _r(correlations[p]["spearman"])] for p in row_order(correlations)]
    notes = [f"Over every learning-curve evaluation of every seed (pooled): the mean D of "
             f"`{model}` (`train.monitor_reward`) on the evaluation dialogues against their "
             "success rate. The reward model never saw these policies' dialogues, so a positive "
             f"correlation says its D tracks dialogue quality. \"{NA}\": fewer than three "
             "evaluations or a constant column."]
    body = markdown_table(header, rows)
    return f"## {title}\n\n{body}\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def _r(v: float | None) -> str:
    return NA if v is None or (isinstance(v, float) and math.isnan(v)) else number(v, 3)
