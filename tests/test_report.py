"""The report: tables from synthetic evaluation files, curve aggregation over seeds, figures,
reports/metrics.json and the stage's error behaviour."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from rich.console import Console

from dpwa_cli.digests import file_sha256
from dpwa_cli.errors import DpwaError
from dpwa_cli.pipeline import report
from dpwa_cli.report import aggregate, paper, tables
from dpwa_cli.report.figures import write_figures
from dpwa_cli.report.tables import ReportContext

REPO = Path(__file__).resolve().parents[1]
CTX = ReportContext(git_rev="abc1234", profile="quick", split_map="mirror")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def eval_entry(pair: str, success: float | None = 0.8766, success_std: float | None = 0.0123,
               turns: float = 14.5, frames: int = 100000, seeds=(0, 1, 2),
               best: tuple[int, ...] | None = (5000, 10000, 15000), **settings) -> dict:
    """An eval file; ``best``: each seed's best-checkpoint frame (None: not recorded)."""
    keys = aggregate.EVAL_KEYS
    mean = dict.fromkeys(keys, 0.5) | {"success": success, "turns": turns, "system_actions": 7.0}
    std = dict.fromkeys(keys, 0.01) | {"success": success_std, "turns": 0.25}
    agent, _, reward = pair.partition("-")
    per_seed = {str(s): mean | ({"frames": best[i]} if best is not None else {})
                for i, s in enumerate(seeds)}
    return {"pair": pair, "agent": agent, "reward": reward, "frames": frames, "seeds": list(seeds),
            "dialogues": 1000, "profile": "quick", "split_map": "mirror",
            "per_seed": per_seed, "mean": mean, "std": std, **settings}


def write_eval(metrics_dir: Path, entry: dict, name: str | None = None) -> None:
    path = metrics_dir / "eval" / f"{name or entry['pair']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(entry))


def write_curve(policy_dir: Path, pair: str, seed: int, rows: list[dict]) -> None:
    path = policy_dir / pair / f"seed{seed}" / "curve.tsv"
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = list(rows[0])
    lines = ["\t".join(cols)] + ["\t".join("" if r.get(c) is None else str(r[c]) for c in cols)
                                 for r in rows]
    path.write_text("\n".join(lines) + "\n")


def simple_curve(policy_dir: Path, pair: str, seeds=(0, 1), monitor: bool = False) -> None:
    for seed in seeds:
        rows = [{"frames": f, "success": min(1.0, 0.1 * i + 0.05 * seed), "complete": 0.1 * i,
                 "turns": 30 - i, "return": -40 + 10 * i,
                 **({"reward_monitor": 0.3 + 0.05 * i} if monitor else {})}
                for i, f in enumerate(range(0, 5000, 1000))]
        write_curve(policy_dir, pair, seed, rows)


REWARD = {"name": "gan-vae-full", "encoder": "vae", "action_repr": "onehot", "epochs": 40,
          "n_train": 7286, "auc_val": 0.911, "auc_val_hotel": 0.91, "d_real_val": 0.745834,
          "auc_val_generated": 0.97, "neg_generated": 0.5, "neg_swapped": 0.25,
          "neg_history": 0.25,
          "d_swapped_val": 0.246, "d_fake_val": 0.4977, "d_real_val_hotel": 0.7389}
DATA = {"split_map": "mirror", "vocab": {"size": 300, "recipe": "reference", "counts": "train"},
        **{s: {"dialogues": 999, "rows": 7286, "system_turns": 7365, "empty_system_acts": 79,
               "dst_joint_accuracy": 0.5367, "dst_slot_accuracy": 0.9698, "mapped_exact": 0.6253,
               "mapped_subset": 0.367, "mapped_nearest": 0.0077, "distinct_actions": 247}
           for s in ("train", "val", "test")}}


def write_inputs(tmp: Path) -> tuple[Path, Path]:
    metrics_dir, policy_dir = tmp / "metrics", tmp / "models" / "policy"
    (metrics_dir / "reward").mkdir(parents=True)
    (metrics_dir / "reward" / "gan-vae-full.json").write_text(json.dumps(REWARD))
    (metrics_dir / "data.json").write_text(json.dumps(DATA))
    for pair, seeds in (("dqn-human", (0, 1)), ("dqn-gan-vae", (0, 1)), ("rule", (0,)),
                        ("transfer-dqn-gan-vae-nohotel", (0,))):  # simple_curve's seeds
        write_eval(metrics_dir, eval_entry(pair, seeds=seeds, frames=4000,
                                           best=(1000, 2000)[:len(seeds)]))
    simple_curve(policy_dir, "dqn-human", monitor=True)
    simple_curve(policy_dir, "dqn-gan-vae", monitor=True)
    simple_curve(policy_dir, "transfer-dqn-gan-vae-nohotel", seeds=(0,))
    return metrics_dir, policy_dir


def table_rows(markdown: str, title: str) -> dict[str, list[str]]:
    """The rows of the Markdown table under heading ``title``, keyed by their first `code` cell."""
    section = markdown.split(f"## {title}", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        if line.startswith("| ") and "`" in line:
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            rows[next(c for c in cells if c.startswith("`")).strip("`")] = cells
    return rows


# ---------------------------------------------------------------------------------- tables
def test_table1_mean_std_not_run_paper_columns_and_settings():
    evals = {"dqn-human": eval_entry("dqn-human")}
    md = tables.table1(evals, CTX)
    header = next(line for line in md.splitlines() if line.startswith("| agent"))
    for col in ("success (ours, mean ± std)", "avg turns (user+system, ours)", "success (paper)",
                "avg turn (system actions + 1, ours)", "avg turn (paper)"):
        assert col in header
    rows = table_rows(md, "Table 1: DQN family")
    assert list(rows) == list(paper.TABLE1)  # the paper's row order
    # system actions + 1: the paper code's turn count, beside the paper's own column
    assert rows["dqn-human"][2:10] == ["0.877 ± 0.012", "14.50 ± 0.25", "7.00 ± 0.01", "10000",
                                       "", "0.870", "8.00 ± 0.01", "14.960"]
    assert rows["wdqn-human"][2:6] == ["not run"] * 4
    assert rows["wdqn-human"][7:10] == ["0.906", "not run", "13.580"]  # paper numbers when not run
    # the intervals of the three means (equal seeds: a point) and the frames to 0.5 / 0.8
    assert rows["dqn-human"][10:] == ["[0.877, 0.877]", "[14.50, 14.50]", "[7.00, 7.00]",
                                      "—", "—"]  # no curve in the context
    assert rows["wdqn-human"][10:] == ["not run"] * 5
    assert "git revision: abc1234" in md and "profile: quick" in md and "split map: mirror" in md
    assert "frames: 100000" in md and "seeds: 3 (0, 1, 2)" in md
    assert "evaluation dialogues: 1000" in md
    assert "does not define" in md  # the note on the paper's unclear "average turn"


def test_null_values_and_mixed_settings():
    evals = {"dqn-human": eval_entry("dqn-human", success=None),
             "dqn-gan-vae": eval_entry("dqn-gan-vae", success_std=None, frames=5000,
                                       profile="paper")}
    rows = table_rows(tables.table1(evals, CTX), "Table 1: DQN family")
    assert rows["dqn-human"][2] == "n/a"
    assert rows["dqn-gan-vae"][2] == "0.877"
    line = tables.settings_line(evals, CTX)
    assert "frames: 100000 (dqn-human); 5000 (dqn-gan-vae)" in line
    assert "(params.yaml now: quick)" in line  # an eval file's profile differs from params.yaml


def test_other_tables():
    evals = {p: eval_entry(p) for p in ("ppo-human", "gail-adv", "random", "dqn-strange",
                                        "transfer-zzz", "transfer-dqn-human")}
    ppo = tables.ppo_table(evals, CTX)
    assert "success (paper, §5.2 text)" in ppo
    rows = table_rows(ppo, "PPO family")
    assert list(rows) == list(tables.PPO_FAMILY)
    assert rows["gail-adv"][7] == paper.PPO_TEXT["gail-adv"]
    assert rows["airl-adv"][2] == "not run"
    base = table_rows(tables.baselines_table(evals, CTX), "Baselines")
    assert base["random"][2] == "0.877 ± 0.012" and base["rule"][2] == "not run"
    transfer = tables.transfer_table(evals, CTX)
    assert list(table_rows(transfer, "Transfer")) == ["transfer-dqn-human", "transfer-zzz"]
    assert "not run" in tables.transfer_table({}, CTX)
    assert list(table_rows(tables.other_table(evals, CTX), "Other")) == ["dqn-strange"]
    assert tables.other_table({}, CTX) == ""


def test_results_markdown_has_only_paper_numbers_without_evaluations(tmp_path):
    (tmp_path / "metrics" / "eval").mkdir(parents=True)  # no evaluation yet
    report.run({"data": {"split_map": "mirror"}}, tmp_path / "metrics", tmp_path / "policy",
               tmp_path / "reports", "abc1234")
    md = (tmp_path / "reports" / "results.md").read_text()
    for title, ours in (("Table 1: DQN family", slice(2, 5)), ("PPO family", slice(2, 5)),
                        ("Baselines", slice(2, 8))):
        for cells in table_rows(md, title).values():
            assert set(cells[ours]) == {"not run"}
    assert "Profile: **paper**" in md  # base.profile defaults to paper
    assert md.count("skipped: no learning curve yet") == 5  # Figs. 1-4 and the Q figure
    assert not list((tmp_path / "reports" / "figures").iterdir())
    assert json.loads((tmp_path / "reports" / "metrics.json").read_text()) == {}


def test_main_table_renders():
    table = tables.main_table({"dqn-gan-vae": eval_entry("dqn-gan-vae")}, CTX)
    assert table.row_count == len(paper.TABLE1) + len(tables.BASELINES)
    out = io.StringIO()
    Console(file=out, width=200).print(table)
    text = out.getvalue()
    assert "0.877 ± 0.012" in text and "0.985" in text and "not run" in text
    assert "abc1234" in text


def test_main_table_from_stage(tmp_path):
    metrics_dir, _ = write_inputs(tmp_path)
    (tmp_path / "params.yaml").write_text("base: {profile: quick}\ndata: {split_map: mirror}\n")
    table = report.main_table(metrics_dir, tmp_path / "params.yaml", git_rev="r1")
    assert table.row_count == len(paper.TABLE1) + len(tables.BASELINES)


# ------------------------------------------------------------------------------ aggregation
def test_aggregate_two_seeds_with_different_lengths(tmp_path):
    write_curve(tmp_path, "p", 0, [{"frames": 0, "success": 0.0, "reward_monitor": 0.2, "x": 1},
                                   {"frames": 100, "success": 0.5, "reward_monitor": 0.4, "x": 1},
                                   {"frames": 200, "success": 1.0, "reward_monitor": 0.6, "x": 1}])
    write_curve(tmp_path, "p", 1, [{"frames": 0, "success": 0.2, "reward_monitor": None},
                                   {"frames": 100, "success": 0.7, "reward_monitor": 0.8}])
    curve = aggregate.pair_curve(tmp_path, "p")
    assert list(curve.columns) == ["frames", "success_mean", "success_std", "reward_monitor_mean",
                                   "reward_monitor_std", "seeds"]  # x: only in seed 0
    assert curve["frames"].tolist() == [0, 100]  # the common frames
    np.testing.assert_allclose(curve["success_mean"], [0.1, 0.6])
    np.testing.assert_allclose(curve["success_std"], [0.1, 0.1])  # population std
    np.testing.assert_allclose(curve["reward_monitor_mean"], [0.2, 0.6])  # frame 0: seed 0 only
    np.testing.assert_allclose(curve["reward_monitor_std"], [0.0, 0.2])
    assert curve["seeds"].tolist() == [2, 2]
    tsv = aggregate.curve_tsv(curve).splitlines()
    assert tsv[0].split("\t")[:3] == ["frames", "success_mean", "success_std"]
    assert tsv[1].split("\t")[:3] == ["0", "0.1", "0.1"]
    assert aggregate.pair_curve(tmp_path, "absent") is None
    assert aggregate.curve_pairs(tmp_path) == ["p"]


def test_single_seed_std_is_zero_and_missing_everywhere_is_empty(tmp_path):
    write_curve(tmp_path, "p", 3, [{"frames": 0, "success": 0.5, "reward_monitor": None}])
    curve = aggregate.pair_curve(tmp_path, "p")
    assert curve["success_std"].tolist() == [0.0]
    assert aggregate.curve_tsv(curve).splitlines()[1].split("\t") == ["0", "0.5", "0", "", "", "1"]


@pytest.mark.parametrize("text, message", [
    ("success\n0.5\n", "no 'frames' column"),
    ("frames\tsuccess\n0\t0.1\n0\t0.2\n", "repeats"),
    ("frames\tsuccess\nx\t0.1\n", "whole numbers"),
    ("", "corrupt curve file"),
])
def test_bad_curve_names_the_file(tmp_path, text, message):
    path = tmp_path / "p" / "seed0" / "curve.tsv"
    path.parent.mkdir(parents=True)
    path.write_text(text)
    with pytest.raises(DpwaError, match=message) as err:
        aggregate.pair_curve(tmp_path, "p")
    assert str(path) in str(err.value)


def test_seeds_sharing_no_frame(tmp_path):
    write_curve(tmp_path, "p", 0, [{"frames": 0, "success": 0.1}])
    write_curve(tmp_path, "p", 1, [{"frames": 5, "success": 0.1}])
    with pytest.raises(DpwaError, match="share no evaluation frame"):
        aggregate.pair_curve(tmp_path, "p")


def test_eval_files_missing_skipped_corrupt_named(tmp_path):
    assert aggregate.load_evals(tmp_path / "nothing") == {}
    write_eval(tmp_path, eval_entry("dqn-human"))
    assert list(aggregate.load_evals(tmp_path / "eval")) == ["dqn-human"]
    assert aggregate.load_eval(tmp_path / "eval" / "absent.json") is None
    bad = tmp_path / "eval" / "dqn-gan-ae.json"
    for text, message in (("{not json", "corrupt evaluation file"),
                          ("[1, 2]", "JSON object"),
                          ('{"pair": "x"}', "no 'mean'"),
                          ('{"mean": {"success": "high"}}', "mean.success")):
        bad.write_text(text)
        with pytest.raises(DpwaError, match=message) as err:
            aggregate.load_evals(tmp_path / "eval")
        assert str(bad) in str(err.value)


@pytest.mark.slow
def test_stage_exits_with_one_line_error_on_corrupt_eval(tmp_path):
    write_eval(tmp_path / "metrics", eval_entry("dqn-human"))
    (tmp_path / "metrics" / "eval" / "rule.json").write_text("{")
    (tmp_path / "params.yaml").write_text("data: {split_map: mirror}\n")
    proc = subprocess.run([sys.executable, "-m", "stages.report", "--params",
                           str(tmp_path / "params.yaml"), "--metrics-dir",
                           str(tmp_path / "metrics"), "--policy-dir", str(tmp_path / "policy"),
                           "--out", str(tmp_path / "reports")], cwd=REPO, capture_output=True,
                          text=True)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        f"error: {tmp_path / 'metrics' / 'eval' / 'rule.json'}: corrupt evaluation file "
        "(JSONDecodeError)"]
    assert not (tmp_path / "reports").exists()


# ---------------------------------------------------------------------- figures and stage
@pytest.mark.slow
def test_stage_writes_everything(tmp_path):
    metrics_dir, policy_dir = write_inputs(tmp_path)
    out = tmp_path / "reports"
    p = {"base": {"profile": "quick"}, "data": {"split_map": "mirror"},
         "train": {"eval_every": 1000}}
    summary = report.run(p, metrics_dir, policy_dir, out, "abc1234")

    figs = out / "figures"
    assert sorted(f.name for f in figs.iterdir()) == ["dqn_family.png",
                                                      "reward_during_training.png", "transfer.png"]
    for f in figs.iterdir():
        data = f.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 1000
    md = (out / "results.md").read_text()
    assert "![Fig. 1: learning curves of the DQN family](figures/dqn_family.png)" in md
    assert "figures/transfer.png)" in md
    assert "Fig. 3: learning curves of the PPO family (`figures/ppo_family.png`): skipped" in md
    assert table_rows(md, "Transfer")["transfer-dqn-gan-vae-nohotel"][3] == "0.877 ± 0.012"
    reward_row = table_rows(md, "Reward models")["gan-vae-full"]
    assert reward_row[3] == "0.5/0.25/0.25"  # the negatives' mix it was trained with
    assert reward_row[6:10] == ["0.911", "0.970", "0.910", "0.746"]  # AUCs, D human
    assert "| train | 999 | 7365 | 7286 | 79 | 0.537 |" in md

    assert sorted(f.name for f in (out / "curves").iterdir()) == [
        "dqn-gan-vae.tsv", "dqn-human.tsv", "transfer-dqn-gan-vae-nohotel.tsv"]
    curve = pd.read_csv(out / "curves" / "dqn-human.tsv", sep="\t")
    assert {"frames", "success_mean", "success_std", "reward_monitor_mean", "seeds"} <= set(curve)

    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics == summary
    assert set(metrics) == {"dqn-human", "dqn-gan-vae", "rule", "transfer-dqn-gan-vae-nohotel",
                            "reward", "data"}
    assert metrics["dqn-human"] == {"success": 0.8766, "turns": 14.5}
    assert metrics["reward"] == {"gan-vae-full": {"auc": 0.911, "auc_hotel": 0.91,
                                                  "auc_generated": 0.97, "d_human": 0.745834}}
    assert metrics["data"] == {"train_dialogues": 999, "train_rows": 7286, "vocab_size": 300,
                               "mapped_exact": 0.6253, "dst_joint_accuracy": 0.5367}

    # rerun: byte-identical outputs (no timestamps in the PNGs)
    before = {f.relative_to(out): f.read_bytes() for f in out.rglob("*") if f.is_file()}
    report.run(p, metrics_dir, policy_dir, out, "abc1234")
    after = {f.relative_to(out): f.read_bytes() for f in out.rglob("*") if f.is_file()}
    assert before == after


def test_null_metrics_left_out_of_metrics_json(tmp_path):
    write_eval(tmp_path / "metrics", eval_entry("dqn-human", success=None, seeds=(0, 1),
                                                frames=4000))
    simple_curve(tmp_path / "policy", "dqn-human")
    summary = report.run({"data": {"split_map": "mirror"}, "train": {"eval_every": 1000}},
                         tmp_path / "metrics",
                         tmp_path / "policy", tmp_path / "reports", "r")
    assert summary == {"dqn-human": {"turns": 14.5}}


def test_figures_skipped_when_no_curves(tmp_path):
    results = write_figures(tmp_path / "f", {}, {}, {})
    assert [r.written for r in results] == [False] * 5
    assert all("skipped" in r.note for r in results)
    assert not list((tmp_path / "f").iterdir())


def test_reward_figure_needs_the_monitor_column(tmp_path):
    simple_curve(tmp_path / "policy", "dqn-human", monitor=False)
    curves = aggregate.all_curves(tmp_path / "policy")
    written = {r.file: r.written for r in write_figures(tmp_path / "f", curves, {}, {})}
    assert written == {"dqn_family.png": True, "reward_during_training.png": False,
                       "ppo_family.png": False, "transfer.png": False,
                       "dqn_q_values.png": False}  # the curve has no q_own column


def test_git_revision_outside_a_repository(tmp_path):
    assert report.git_revision(tmp_path) == "unknown"


# ------------------------------------------------------------ honest rows, worlds, judges
def test_best_checkpoint_frame_and_the_curve_flags_in_every_table():
    evals = {"gail-adv": eval_entry("gail-adv", best=(0, 0, 0)),
             "airl-adv": eval_entry("airl-adv", best=(0, 5000, 0)),
             "ppo-human": eval_entry("ppo-human", best=(5000, 10000, 30000)),
             "supervised-warmup": eval_entry("supervised-warmup", seeds=(0,), best=None)}
    ctx = replace(CTX, flags={"gail-adv": "no gain", "dqn-human": "collapsed",
                              "transfer-dqn-human": "still rising", "x-y": "no gain"})
    rows = table_rows(tables.ppo_table(evals, ctx), "PPO family")
    assert rows["gail-adv"][5:7] == ["0", "no gain"]
    assert rows["airl-adv"][5:7] == ["1667", ""]
    assert rows["ppo-human"][5:7] == ["15000", ""]
    assert rows["supervised-warmup"][5:7] == ["n/a", ""]  # a baseline has no checkpoint frame
    assert rows["supervised-tf"][5] == "not run"
    t1 = table_rows(tables.table1({"dqn-human": eval_entry("dqn-human", best=(0, 0, 0))}, ctx),
                    "Table 1")
    assert t1["dqn-human"][5:7] == ["0", "collapsed"]
    transfer = table_rows(tables.transfer_table(
        {"transfer-dqn-human": eval_entry("transfer-dqn-human", best=(0, 5000, 5000))}, ctx),
        "Transfer")
    assert transfer["transfer-dqn-human"][7:9] == ["3333", "still rising"]
    other = table_rows(tables.other_table({"x-y": eval_entry("x-y", best=(0, 0, 0))}, ctx),
                       "Other")
    assert other["x-y"][-2:] == ["0", "no gain"]


def _curve(success, std=0.05, seeds=8, step=10_000):
    return [{"frames": i * step, "success_mean": s, "success_std": std, "seeds": seeds}
            for i, s in enumerate(success)]


def test_curve_flags():
    from dpwa_cli.report.flags import COLLAPSED, NO_GAIN, STILL_RISING, curve_flags

    assert curve_flags(_curve([0.0, 0.3, 0.5, 0.6, 0.62, 0.62, 0.61, 0.62, 0.62, 0.62])) == []
    # the WDQN-keep shape: a mid-training peak, then down by more than 0.1
    assert curve_flags(_curve([0.0, 0.3, 0.45, 0.4, 0.3, 0.25, 0.22, 0.23, 0.22, 0.22])) == [
        COLLAPSED]
    # still climbing 0.04 per 10k frames at the end
    assert curve_flags(_curve([0.0, 0.05, 0.1, 0.14, 0.2, 0.24, 0.28, 0.32, 0.36, 0.4])) == [
        STILL_RISING]
    # supervised-tf: the best point is noise above the start (within two standard errors)
    assert curve_flags(_curve([0.437, 0.43, 0.44, 0.45, 0.43, 0.42, 0.44, 0.43, 0.42, 0.424],
                              std=0.06)) == [NO_GAIN]
    # the same rise with tiny errors is a gain
    assert curve_flags(_curve([0.40, 0.43, 0.44, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45, 0.45],
                              std=0.001)) == []
    assert curve_flags(_curve([0.5])) == []


def with_worlds(e: dict, **worlds: float) -> dict:
    return e | {"world": "paper",
                "worlds": {w: {"mean": {"success": s}, "std": {"success": 0.01},
                               "per_seed": {}} for w, s in worlds.items()}}


def test_worlds_and_judges_table(tmp_path):
    from dpwa_cli.report import worlds

    evals = {"ppo-human": with_worlds(eval_entry("ppo-human"), paper=0.91, convlab2=0.64),
             "rule": with_worlds(eval_entry("rule"), paper=0.99, convlab2=0.97),
             "dqn-human": eval_entry("dqn-human", world="paper"),  # older file: no `worlds`
             "dqn-gan-ae": eval_entry("dqn-gan-ae")}  # older still: no `world` either
    judges = {"rule": {"convlab1": {"complete": 0.98, "success": 0.96},
                       "convlab2": {"complete": 0.99, "success": 0.97}},
              "models/policy/ppo-human/seed0": {"convlab1": {"complete": 0.6, "success": 0.5}},
              "models/policy/ppo-human/seed1": {"convlab1": {"complete": 0.8, "success": 0.7},
                                                "convlab2": {"success": 0.65}},
              "warm-start": {"convlab2": {"complete": 0.5, "success": 0.49}}}
    path = tmp_path / "judges.json"
    path.write_text(json.dumps(judges))
    md = worlds.worlds_table(evals, worlds.load_judges(path))
    header = next(line for line in md.splitlines() if line.startswith("| agent"))
    assert [c.strip() for c in header.strip("|").split(" | ")][2:] == [
        "success, paper's world (ConvLab-1 fork)", "success, ConvLab-2 world",
        "ConvLab-1 judge: complete", "ConvLab-1 judge: strict", "ConvLab-2 judge: success"]
    rows = table_rows(md, "Every policy")
    assert list(rows) == ["dqn-human", "dqn-gan-ae", "supervised-warmup", "ppo-human", "rule"]
    assert rows["ppo-human"][2:] == ["0.910 ± 0.010", "0.640 ± 0.010", "0.700 ± 0.100 (2 seeds)",
                                     "0.600 ± 0.100 (2 seeds)", "0.650 ± 0.000 (1 seed)"]
    assert rows["rule"][4:] == ["0.980 ± 0.000 (1 seed)", "0.960 ± 0.000 (1 seed)",
                                "0.970 ± 0.000 (1 seed)"]
    assert rows["dqn-human"][2:4] == ["0.877 ± 0.012", "n/a"]  # top level = its `world`
    assert rows["dqn-gan-ae"][2:] == ["n/a", "n/a", "—", "—", "—"]
    assert rows["supervised-warmup"][2:] == ["n/a", "n/a", "—", "—", "0.490 ± 0.000 (1 seed)"]
    # no judge file: world columns only, and the report says so
    md = worlds.worlds_table(evals, worlds.load_judges(tmp_path / "absent.json"))
    assert "ConvLab-1 judge" not in md.split("\n- ")[0] and "No judge results" in md
    assert worlds.judge_pair("./models/policy/dqn-gan-vae/seed7/") == ("dqn-gan-vae", 7)


@pytest.mark.parametrize("text, message", [
    ("[1]", "JSON object"),
    ('{"rule": 1}', "'rule' must map judge names"),
    ('{"rule": {"convlab1": []}}', "'rule'.'convlab1' must be an object"),
    ('{"rule": {"convlab1": {"success": "high"}}}', "'rule'.'convlab1'.success must be a number"),
])
def test_bad_judge_file_names_the_file_and_key(tmp_path, text, message):
    from dpwa_cli.report import worlds

    path = tmp_path / "judges.json"
    path.write_text(text)
    with pytest.raises(DpwaError, match=message) as err:
        worlds.load_judges(path)
    assert str(path) in str(err.value)


def test_stage_reads_judges_and_reports_claims_and_monitor_correlation(tmp_path):
    metrics_dir, policy_dir = write_inputs(tmp_path)
    out = tmp_path / "reports"
    out.mkdir()
    best = policy_dir / "dqn-human/seed0/best.pt"
    best.write_bytes(b"the judged policy")
    (out / "judges.json").write_text(json.dumps(
        {"models/policy/dqn-human/seed0": {"convlab1": {"complete": 0.4, "success": 0.3,
                                                        "model_sha256": file_sha256(best)}}}))
    report.run({"data": {"split_map": "mirror"}, "train": {"eval_every": 1000}}, metrics_dir,
               policy_dir, out, "r")
    md = (out / "results.md").read_text()
    assert table_rows(md, "Every policy")["dqn-human"][-2:] == ["0.400 ± 0.000 (1 seed)",
                                                                "0.300 ± 0.000 (1 seed)"]
    claims_rows = table_rows(md, "Claims")
    assert len(claims_rows) == 0  # comparison cells are names, not `code`
    assert "DQN: GAN-VAE > GAN-AE > Human" in md and "**not run**" in md
    corr = table_rows(md, "Reward model's mean D")
    # simple_curve: success 0.1 i + 0.05 seed, monitor 0.3 + 0.05 i over 5 evaluations x 2 seeds
    assert corr["dqn-human"][2:4] == ["10", "2"]
    d = [0.3 + 0.05 * i for _ in range(2) for i in range(5)]
    s = [min(1.0, 0.1 * i + 0.05 * seed) for seed in range(2) for i in range(5)]
    from dpwa_cli.report.stats import pearson

    assert corr["dqn-human"][4] == f"{pearson(d, s):.3f}"
    assert "transfer-dqn-gan-vae-nohotel" not in corr  # its curve has no monitor column


def test_pretrain_table():
    pretrain = {"policy": {"val_accuracy": 0.2223}, "policy_sim": {"success": 0.4},
                "gail": {"negatives": "rollouts", "steps": 1000, "best_step": 900,
                         "d_human": 0.749, "d_policy": 0.218, "d_human_val": 0.733,
                         "d_policy_val": 0.227, "auc_val": 0.9052, "target_auc": 0.8},
                "airl": {"steps": 1000, "d_human": 0.462, "d_policy": 0.515}}  # former scheme
    md = tables.pretrain_table(pretrain, CTX)
    assert "val accuracy 0.222, simulated success 0.400" in md
    rows = table_rows(md, "Warm start")
    assert rows["gail"][1:] == ["rollouts", "1000 (900)", "0.749", "0.218", "0.733", "0.227",
                                "0.905", "0.800"]
    assert rows["airl"][1:4] == ["human_states", "1000 (n/a)", "0.462"]
    assert rows["airl"][5:] == ["n/a"] * 4
    assert "not run" in tables.pretrain_table(None, CTX)


def test_headline_files_are_small_and_per_world() -> None:
    """reports/metrics/: one narrow file per pair (success per world) and per reward model."""
    from dpwa_cli.report.results import headline_files

    evals = {"dqn-human": {"mean": {"success": 0.5, "turns": 12.0},
                           "worlds": {"paper": {"mean": {"success": 0.5}},
                                      "convlab2": {"mean": {"success": 0.4}}}},
             "rule": {"mean": {"success": 1.0, "turns": 9.0}}}
    reward = {"gan-vae-full": {"auc_val": 0.9, "auc_val_generated": 0.8, "d_real_val": 0.7,
                               "g_loss": 1.0}}
    files = headline_files(evals, reward)
    assert files["dqn-human"] == {"success": 0.5, "turns": 12.0, "success_convlab2": 0.4,
                                  "success_paper": 0.5}
    assert files["rule"] == {"success": 1.0, "turns": 9.0}  # an old file without worlds
    assert files["reward-gan-vae-full"] == {"auc": 0.9, "auc_generated": 0.8, "d_human": 0.7}


def test_transfer_diagnosis_section_reads_the_transfer_stage():
    from dpwa_cli.report.diagnosis import TITLE, transfer_diagnosis_section

    assert transfer_diagnosis_section(None) == (
        f"## {TITLE}\n\n{tables.NOT_RUN}: `metrics/transfer.json` does not exist yet.\n")
    part = {"pairs": 10, "mean_log_d_human": -5.414, "mean_log_d_swapped": -4.66,
            "auc_human_vs_swapped": 0.5734, "favourite_domain_share": {"taxi": 0.53, "train": 0.12},
            "human_domain_share": {"hotel": 0.24}}
    text = transfer_diagnosis_section({"held_out": "hotel", "table": "val.parquet", "models": {
        "gan-vae-nohotel": {"held_out": part, "other": {**part, "pairs": 7}}}})
    rows = [ln for ln in text.splitlines() if ln.startswith("| `gan-vae-nohotel`")]
    assert rows == [
        "| `gan-vae-nohotel` | hotel | 10 | -5.41 | -4.66 | 0.573 | taxi 0.53, train 0.12 | hotel 0.24 |",
        "| `gan-vae-nohotel` | other domains | 7 | -5.41 | -4.66 | 0.573 | taxi 0.53, train 0.12 | "
        "hotel 0.24 |"]
    assert "`val.parquet`" in text


# ------------------------------------------------------- exactly the runs the evaluations name
def _evaluated_pair(tmp_path, seeds=(0,), frames=4000):
    metrics_dir = tmp_path / "metrics"
    write_eval(metrics_dir, eval_entry("dqn-human", seeds=seeds, frames=frames,
                                       best=(1000,) * len(seeds)))
    return metrics_dir, tmp_path / "policy"


P = {"data": {"split_map": "mirror"}, "train": {"eval_every": 1000}}


def test_stale_seed_folders_are_never_read(tmp_path):
    """train.seeds lowered from 2 to 1: the evaluation names seed 0 only, so seed 1's old curve
    is left out of the aggregated curve and of the mean-D table."""
    metrics_dir, policy_dir = _evaluated_pair(tmp_path, seeds=(0,))
    simple_curve(policy_dir, "dqn-human", seeds=(0, 1), monitor=True)
    report.run(P, metrics_dir, policy_dir, tmp_path / "reports", "r")
    curve = pd.read_csv(tmp_path / "reports/curves/dqn-human.tsv", sep="\t")
    assert set(curve["seeds"]) == {1}
    assert curve["success_mean"].tolist() == pytest.approx([0.1 * i for i in range(5)])
    corr = table_rows((tmp_path / "reports/results.md").read_text(), "Reward model's mean D")
    assert corr["dqn-human"][2:4] == ["5", "1"]


def test_a_short_curve_is_named_and_nothing_written(tmp_path):
    metrics_dir, policy_dir = _evaluated_pair(tmp_path, seeds=(0, 1))
    simple_curve(policy_dir, "dqn-human", seeds=(0, 1))
    path = policy_dir / "dqn-human/seed1/curve.tsv"
    path.write_text("".join(path.read_text().splitlines(keepends=True)[:4]))  # cut at a row end
    with pytest.raises(DpwaError) as err:
        report.run(P, metrics_dir, policy_dir, tmp_path / "reports", "r")
    assert str(err.value).startswith(f"{path}: 3 evaluations, expected at least 5 ")
    assert not (tmp_path / "reports").exists()


def test_a_missing_curve_of_an_evaluated_seed_is_named(tmp_path):
    metrics_dir, policy_dir = _evaluated_pair(tmp_path, seeds=(0, 1))
    simple_curve(policy_dir, "dqn-human", seeds=(0,))
    with pytest.raises(DpwaError, match=r"seed1/curve.tsv: curve file not found$"):
        report.run(P, metrics_dir, policy_dir, tmp_path / "reports", "r")
    assert not (tmp_path / "reports").exists()


@pytest.mark.parametrize("missing", ["metrics", "metrics/eval"])
def test_dpwa_report_refuses_a_missing_metrics_dir(tmp_path, monkeypatch, missing):
    from typer.testing import CliRunner

    from dpwa_cli.cli import app

    monkeypatch.chdir(tmp_path)
    (tmp_path / "metrics").mkdir()
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(P))
    result = CliRunner().invoke(app, ["report", "--metrics-dir",
                                      "metrics" if missing == "metrics/eval" else "absent"])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    name = "absent: metrics directory not found" if missing == "metrics" else \
        "metrics/eval: no evaluation results"
    assert len(lines) == 1 and lines[0].startswith(f"error: {name}"), result.output
