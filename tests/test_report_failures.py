"""The report's "Why dialogues fail" section, the intervals and frames-to-success columns, on
per-dialogue tables recorded from real simulated dialogues in the tiny world (two worlds)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from dpwa_cli.errors import DpwaError
from dpwa_cli.failures import table
from dpwa_cli.failures.causes import CAUSES
from dpwa_cli.failures.record import play_recorded
from dpwa_cli.pipeline import report
from dpwa_cli.report import failures, intervals
from dpwa_cli.sim.session import aggregate, derive_seed, random_policy, rule_policy
from dpwa_cli.sim.worlds import get_world

WORLDS = ("paper", "convlab2")
GOALS = 40
BASE = 500
PARAMS = {"data": {"split_map": "mirror"}, "train": {"eval_every": 1000}}


def _played(res, world: str, policy: str, seed: int) -> list:
    session = replace(res, world=get_world(world)).session()
    out = []
    for g in range(BASE, BASE + GOALS):
        act = (rule_policy(session.db) if policy == "rule"
               else random_policy(derive_seed(g + 1000 * seed, "policy"), len(res.vocab)))
        out.append(play_recorded(session, g, act))
    return out


def _recorded(res, name: str, policy: str, seeds: tuple[int, ...]) -> tuple[dict, list[dict]]:
    """An eval file and its per-dialogue rows, as the evaluate stage writes them."""
    by_world, rows = {}, []
    for world in WORLDS:
        per_seed = {}
        for seed in seeds:
            played = _played(res, world, policy, seed)
            per_seed[str(seed)] = {k: aggregate([p.metrics for p in played])[k]
                                   for k in ("success", "turns", "system_actions")}
            rows += table.rows_of(played, seed, world, BASE)
        mean = {k: sum(m[k] for m in per_seed.values()) / len(seeds) for k in per_seed["0"]}
        by_world[world] = {"per_seed": per_seed, "mean": mean, "std": dict.fromkeys(mean, 0.0)}
    entry = {"pair": name, "agent": name, "reward": None, "frames": 0, "seeds": list(seeds),
             "dialogues": GOALS, "profile": "quick", "split_map": "mirror", "world": WORLDS[0],
             **by_world[WORLDS[0]], "worlds": by_world}
    return entry, rows


@pytest.fixture(scope="module")
def project(res, tmp_path_factory):
    """metrics/eval and metrics/dialogues of the rule and random baselines and of a two-seed
    random "pair" (dqn-human), and that pair's one-row curves."""
    root = tmp_path_factory.mktemp("failures")
    metrics_dir, policy_dir = root / "metrics", root / "policy"
    for name, policy, seeds in (("rule", "rule", (0,)), ("random", "random", (0,)),
                                ("dqn-human", "random", (0, 1))):
        entry, rows = _recorded(res, name, policy, seeds)
        (metrics_dir / "eval").mkdir(parents=True, exist_ok=True)
        (metrics_dir / "eval" / f"{name}.json").write_text(json.dumps(entry))
        table.write(metrics_dir / "dialogues" / f"{name}.parquet", rows)
    for seed in (0, 1):
        curve = policy_dir / "dqn-human" / f"seed{seed}" / "curve.tsv"
        curve.parent.mkdir(parents=True)
        curve.write_text("frames\tsuccess\n0\t0.1\n")
    return metrics_dir, policy_dir, root


def _tables(metrics_dir: Path) -> dict[str, pd.DataFrame]:
    evals = report._evals(metrics_dir)
    return report.dialogue_tables(metrics_dir, evals)


def test_shares_sum_to_one_and_failure_is_one_minus_success(project):
    """For every pair and world: the primary-cause shares sum to 1 over the failed dialogues,
    and the failure rate is 1 − the eval file's success (mean over its seeds)."""
    metrics_dir = project[0]
    evals = report._evals(metrics_dir)
    dialogues = _tables(metrics_dir)
    assert set(dialogues) == {"rule", "random", "dqn-human"}
    for pair, df in dialogues.items():
        for world, s in failures.cause_summary(df, CAUSES).items():
            success = evals[pair]["worlds"][world]["mean"]["success"]
            assert s["failure_rate"] == pytest.approx(1 - success, abs=1e-12), (pair, world)
            if s["failure_rate"]:
                assert sum(s["shares"].values()) == pytest.approx(1.0, abs=1e-12), (pair, world)
                assert sum(s["rates"].values()) == pytest.approx(s["failure_rate"], abs=1e-12)


def test_agreement_and_domains(project):
    dialogues = _tables(project[0])
    for world, a in failures.agreement(dialogues["dqn-human"], dialogues["rule"]).items():
        assert a["goals"] == GOALS and a["seeds"] == 2
        assert a["all"] + a["none"] + a["some"] == pytest.approx(1.0)
        rows = dialogues["dqn-human"][dialogues["dqn-human"]["world"] == world]
        solved = rows.groupby("goal")["success"].sum()
        assert a["none"] == (solved == 0).sum() / GOALS
        rule = dialogues["rule"][dialogues["rule"]["world"] == world]
        won = set(rule.loc[rule["success"], "goal"])
        assert a["rule_solved"] == len(won)
        assert a["pair_fails"] == sum(1 for g in won if solved[g] == 0)
    by_domain = failures.domain_success(dialogues["random"])["paper"]
    df = dialogues["random"][dialogues["random"]["world"] == "paper"]
    for d, (rate, n) in by_domain.items():
        has = df[[d in list(x) for x in df["domains"]]]
        assert n == len(has) and rate == pytest.approx(has["success"].mean())


def test_a_stale_table_is_refused(project, tmp_path):
    import shutil

    metrics_dir = tmp_path / "metrics"
    shutil.copytree(project[0], metrics_dir)
    path = metrics_dir / "dialogues" / "random.parquet"
    rows = table.read(path).to_pylist()
    flip = next(i for i, r in enumerate(rows) if not r["success"])
    rows[flip] = {**rows[flip], "success": True, "cause": None, "secondary": []}
    table.write(path, rows)
    with pytest.raises(DpwaError, match="random.parquet: seed 0 in .*success .*eval file says"):
        _tables(metrics_dir)


def test_report_has_the_section_the_figure_and_is_byte_deterministic(project):
    metrics_dir, policy_dir, root = project
    outs = []
    for k in (1, 2):
        out = root / f"reports{k}"
        summary = report.run(PARAMS, metrics_dir, policy_dir, out, "abc1234")
        outs.append(out)
    md = (outs[0] / "results.md").read_text()
    for heading in ("## Why dialogues fail", "### Primary causes", "### The worlds side by side",
                    "### Success per goal domain", "### Per-goal agreement across seeds"):
        assert heading in md, heading
    assert f"figures/{failures.FIGURE_FILE}" in md
    assert "P(A > B) [95 % CI]" in md and "frames to 0.5 success" in md
    for name in ("results.md", f"figures/{failures.FIGURE_FILE}", "metrics.json"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    assert set(summary["failures"]) == {"dqn-human", "rule", "random"}
    row = next(line for line in md.splitlines() if line.startswith("| DQN(Human) | `dqn-human` |"))
    assert "| [0.000, 0.050] |" in row  # the interval of the two seeds' success
    assert row.endswith("| not reached | not reached |")  # its curve stays at 0.1


def test_first_reach_and_the_columns():
    curve = pd.DataFrame({"frames": [0, 2500, 5000, 7500], "success_mean": [0.1, 0.5, 0.7, 0.85]})
    assert intervals.first_reach(curve, 0.5) == 2500 and intervals.first_reach(curve, 0.8) == 7500
    assert intervals.first_reach(curve, 0.9) is None
    assert intervals.reach_of({"x": curve}) == {"x": (2500, 7500)}
    assert intervals.reach_cells("x", {}, {"x": (2500, None)}, "not run") == ["2.5k",
                                                                              "not reached"]
    assert intervals.reach_cells("y", {}, {}, "not run") == ["—", "—"]
    assert intervals.reach_cells("x", None, {}, "not run") == ["not run", "not run"]


def test_the_check_reads_the_eval_files_six_decimals():
    """An eval file stores 6 decimals (dpwa_cli/metrics.py): 1 success in 3 is 0.333333 there."""
    df = pd.DataFrame({"world": ["paper"] * 3, "seed": [0] * 3, "success": [True, False, False]})
    entry = {"dialogues": 3, "worlds": {"paper": {"per_seed": {"0": {"success": 0.333333}}}}}
    failures.check_against_evals({"x": df}, {"x": entry}, {"x": "x.parquet"})
    entry["worlds"]["paper"]["per_seed"]["0"]["success"] = 0.333334
    with pytest.raises(DpwaError, match="x.parquet: seed 0 in paper"):
        failures.check_against_evals({"x": df}, {"x": entry}, {"x": "x.parquet"})
