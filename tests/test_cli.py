"""The `dpwa` command line on hand-made fixtures: commands run, errors are one line."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from dpwa_cli.cli import app
from dpwa_cli.data.convlab import save_split
from dpwa_cli.multiwoz.actions import reference_prefix
from tests.fixtures.tiny_world import write_db
from tests.helpers import repo_params

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


@pytest.fixture()
def workdir(tmp_path: Path, monkeypatch) -> Path:
    """A working directory with a params file and a tiny raw corpus in data/raw/multiwoz."""
    tiny = json.loads((REPO / "tests/fixtures/convlab/tiny.json").read_text())
    raw = tmp_path / "data/raw/multiwoz"
    write_db(raw / "db")
    for name in ("train", "val", "test"):
        save_split(tiny, raw / f"{name}.json.zip")
    p = repo_params()
    p["vocab"]["size"] = len(reference_prefix()) + 2
    p["vocab"]["counts"] = "train"  # the tiny corpus has no da_slot_cnt.json
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(p))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_preprocess_vocab_inspect(workdir: Path) -> None:
    result = runner.invoke(app, ["preprocess"])
    assert result.exit_code == 0, result.output
    assert (workdir / "data/processed/train.parquet").exists()
    result = runner.invoke(app, ["vocab"])
    assert result.exit_code == 0, result.output
    assert json.loads((workdir / "metrics/data.json").read_text())["vocab"]["size"] > 140
    result = runner.invoke(app, ["inspect", "state", "TINY001.json", "1"])
    assert result.exit_code == 0, result.output
    # the user informed hotel area and stars before system turn 1
    assert "info/hotel/area=filled" in result.output
    assert "info/hotel/stars=filled" in result.output
    assert "user/Hotel-Inform-Area" in result.output


def test_inspect_unknown_row_is_one_line_error(workdir: Path) -> None:
    assert runner.invoke(app, ["preprocess"]).exit_code == 0
    result = runner.invoke(app, ["inspect", "state", "NOPE", "1"])
    assert result.exit_code == 1
    assert "NOPE" in result.output and result.output.strip().count("\n") == 0


def test_bad_params_key_is_named(workdir: Path) -> None:
    p = yaml.safe_load((workdir / "params.yaml").read_text())
    p["data"]["split_map"] = "nowhere"
    (workdir / "params.yaml").write_text(yaml.safe_dump(p))
    result = runner.invoke(app, ["preprocess"])
    assert result.exit_code == 1
    assert "data.split_map" in result.output
    assert not (workdir / "data/processed").exists()


def test_fetch_from_a_mirror_directory(workdir: Path, monkeypatch) -> None:
    """`dpwa fetch` checks the mirror's files against the manifest: a wrong hash is named."""
    mirror = workdir / "data/raw/multiwoz"
    monkeypatch.setenv("DPWA_MIRROR", str(mirror))
    result = runner.invoke(app, ["fetch", "--dest", str(workdir / "out")])
    assert result.exit_code == 1  # the tiny corpus is not the pinned MultiWOZ file
    # the split map's training file, pinned whichever it is (train.json.zip or val.json.zip)
    assert re.search(r"error: (train|val)\.json\.zip: sha256 mismatch", result.output)
    assert not (workdir / "out").exists()


def test_simulate_chat_synth(workdir: Path) -> None:
    """The simulation commands on the tiny corpus: JSON metrics, a dialogue, a loadable split."""
    from dpwa_cli.data.convlab import load_split

    assert runner.invoke(app, ["preprocess"]).exit_code == 0
    assert runner.invoke(app, ["vocab"]).exit_code == 0
    goals = ["--goal-split", "data/raw/multiwoz/train.json.zip"]  # the fixture's verbatim goals
    result = runner.invoke(app, ["simulate", "--policy", "rule", "--dialogues", "20", "--json",
                                 *goals])
    assert result.exit_code == 0, result.output
    metrics = json.loads(result.output)
    assert metrics["dialogues"] == 20 and 0.0 <= metrics["success"] <= 1.0
    randomly = runner.invoke(app, ["simulate", "--policy", "random", "--dialogues", "20",
                                   "--json", *goals])
    assert metrics["success"] > json.loads(randomly.output)["success"]
    again = json.loads(runner.invoke(app, ["simulate", "--dialogues", "20", "--json", *goals]).output)
    assert again == metrics
    result = runner.invoke(app, ["chat", "--seed", "1", *goals])
    assert result.exit_code == 0 and " user " in result.output and " system " in result.output
    result = runner.invoke(app, ["synth", "--dialogues", "4", "--out", "syn.json.zip", *goals])
    assert result.exit_code == 0, result.output
    assert len(load_split(workdir / "syn.json.zip")) == 4
    bad = runner.invoke(app, ["simulate", "--policy", "oracle", *goals])
    assert bad.exit_code == 2  # a usage error: the choices are an enum
    assert "'oracle' is not one of" in bad.output and "'random'" in bad.output
    missing = runner.invoke(app, ["simulate"])  # no goal model built in this directory
    assert missing.exit_code == 1 and "data/goals/corpus.json" in missing.output
    missing = runner.invoke(app, ["simulate", "--world", "paper"])  # the world's own goal model
    assert missing.exit_code == 1 and "data/goals/convlab1.json" in missing.output


def test_report_prints_the_main_table(workdir: Path) -> None:
    values = {"success": 0.625, "complete": 0.7, "inform_f1": 0.5, "book_rate": 0.4, "turns": 14.2,
              "system_actions": 6.6}
    result = {"pair": "dqn-human", "agent": "dqn", "reward": "human", "frames": 1000,
              "seeds": [0], "dialogues": 10, "profile": "quick", "split_map": "paper",
              "per_seed": {"0": values}, "mean": values, "std": dict.fromkeys(values, 0.0)}
    (workdir / "metrics/eval").mkdir(parents=True)
    (workdir / "metrics/eval/dqn-human.json").write_text(json.dumps(result))
    out = runner.invoke(app, ["report"], terminal_width=200)
    assert out.exit_code == 0, out.output
    assert "DQN(Human)" in out.output and "0.625" in out.output and "0.870" in out.output
    assert "not run" in out.output  # the pairs without an evaluation file


# --- names are enums ----------------------------------------------------------------------------

def test_names_are_the_registry_names_and_help_lists_them() -> None:
    from dpwa_cli.agents.registry import PAIRS
    from dpwa_cli.cli import Agent, BaselineName, Reward, RewardModelName, WorldName
    from dpwa_cli.layout import BASELINES, REWARD_MODELS
    from dpwa_cli.sim.world import WORLD_NAMES

    assert [a.value for a in Agent] == list(dict.fromkeys(s.agent for s in PAIRS.values()))
    assert [r.value for r in Reward] == list(dict.fromkeys(s.reward for s in PAIRS.values()))
    assert tuple(w.value for w in WorldName) == WORLD_NAMES
    assert tuple(b.value for b in BaselineName) == BASELINES
    reward_stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]["reward"]["foreach"]
    assert {m.value for m in RewardModelName} == set(REWARD_MODELS) | set(reward_stages)
    assert set(REWARD_MODELS.values()) <= set(reward_stages)
    out = runner.invoke(app, ["train", "--help"], env={"COLUMNS": "200"}).output
    assert "wdqn-keep" in out and "gan-vae-full-factored" in out
    out = runner.invoke(app, ["simulate", "--help"], env={"COLUMNS": "200"}).output
    assert "paper" in out and "convlab2" in out and "MODULE:FACTORY" in out


# --- one-line errors ----------------------------------------------------------------------------

def _one_line_error(result, *needles: str) -> None:
    assert result.exit_code == 1, result.output
    text = result.output.strip()
    assert text.startswith("error:") and "\n" not in text, text
    for needle in needles:
        assert needle in text, text


def test_bad_numbers_are_one_line_errors(workdir: Path) -> None:
    assert runner.invoke(app, ["preprocess"]).exit_code == 0
    _one_line_error(runner.invoke(app, ["inspect", "state", "MUL0012",
                                        "100000000000000000000000"]), "turn", "expected")
    _one_line_error(runner.invoke(app, ["train", "--agent", "dqn", "--reward", "human",
                                        "--seeds", "-1"]), "--seeds")
    _one_line_error(runner.invoke(app, ["train", "--agent", "dqn", "--reward", "human",
                                        "--frames", "0"]), "--frames")
    _one_line_error(runner.invoke(app, ["train", "--agent", "ppo", "--reward", "gan-ae"]),
                    "ppo-gan-ae: not a valid agent-reward pair")
    # no overrides: the pipeline's stage, which needs the project (dvc.yaml)
    _one_line_error(runner.invoke(app, ["train", "--agent", "dqn", "--reward", "human"]),
                    "dvc.yaml")


# --- reward score ---------------------------------------------------------------------------------

@pytest.mark.slow
def test_reward_score(tmp_path: Path, monkeypatch) -> None:
    """`dpwa reward score` on a tiny trained reward model: the scores of score_split, as a table
    and as JSON; a missing model is a one-line error naming its stage."""
    import dataclasses

    import numpy as np

    from dpwa_cli.reward.autoencoder import AutoencoderConfig, train_autoencoder
    from dpwa_cli.reward.gan import train_reward
    from dpwa_cli.reward.model import RewardModel, score_split
    from tests.fixtures.reward_data import N_ACTIONS, TINY, TRAIN, VAL, write_pairs_table

    monkeypatch.chdir(tmp_path)
    config = AutoencoderConfig(kind="vae", epochs=1, batch_size=64, hidden=16, latent=8)
    encoder, _ = train_autoencoder(TRAIN.states, VAL.states, config, progress=False)
    out = tmp_path / "models/reward/gan-vae-full"
    train_reward(TRAIN, VAL, encoder, dataclasses.replace(TINY, epochs=1), out,
                 n_actions=N_ACTIONS, progress=False)
    rows = [{"id": f"d{i // 4}", "domains": list(d), "state": s, "action": int(a)}
            for i, (s, a, d) in enumerate(zip(VAL.states, VAL.actions, VAL.domains, strict=True))]
    (tmp_path / "data/vocab").mkdir(parents=True)
    write_pairs_table(tmp_path / "data/vocab/val.parquet", rows)

    result = runner.invoke(app, ["reward", "score", "--reward", "gan-vae", "--split", "val"],
                           terminal_width=100)
    assert result.exit_code == 0, result.output
    assert "gan-vae on val (200 human pairs)" in result.output and "mean_d_human" in result.output
    as_json = runner.invoke(app, ["reward", "score", "--reward", "gan-vae-full", "--json"])
    assert as_json.exit_code == 0, as_json.output
    got = json.loads(as_json.output)
    want = score_split(RewardModel.load(out / "model.pt"), VAL.states, VAL.actions, 0)
    assert {k: got[k] for k in want} == want and np.isfinite(got["auc_human_vs_swapped"])
    _one_line_error(runner.invoke(app, ["reward", "score", "--reward", "gan-ae"]),
                    "models/reward/gan-ae-full/model.pt", "dvc repro reward@gan-ae-full")
    _one_line_error(runner.invoke(app, ["reward", "score", "--split", "test"]), "test.parquet")


# --- evaluate goes through DVC -------------------------------------------------------------------

FAKE_EVAL = '''
import json, pathlib, sys
pair = sys.argv[1]
runs = pathlib.Path("runs.txt")
runs.write_text(runs.read_text() + pair + "\\n" if runs.exists() else pair + "\\n")
v = {"success": 0.625, "complete": 0.7, "inform_f1": 0.5, "book_rate": 0.4, "turns": 14.2,
     "system_actions": 6.6}
out = pathlib.Path("metrics/eval") / f"{pair}.json"
out.parent.mkdir(parents=True, exist_ok=True)
out.write_text(json.dumps({"pair": pair, "dialogues": 10, "per_seed": {"0": v, "1": v},
                           "mean": v, "std": dict.fromkeys(v, 0.0)}))
'''


@pytest.mark.slow
def test_evaluate_runs_the_dvc_stage_and_prints_it(tmp_path: Path, monkeypatch) -> None:
    """`dpwa evaluate` = `dvc repro evaluate@<pair>` (a stand-in stage here): the stage runs once,
    the second call is DVC's cache; the table keeps its headers at 80 columns."""
    from tests.helpers import dvc_project

    project = tmp_path / "project"
    (project / "models/policy/dqn-human/seed0").mkdir(parents=True)
    (project / "models/policy/dqn-human/seed0/best.pt").write_text("policy")
    (project / "fake_eval.py").write_text(FAKE_EVAL)
    dvc_project(project, {"evaluate": {
        "foreach": ["dqn-human"],
        "do": {"cmd": "python fake_eval.py ${item}",
               "deps": ["fake_eval.py", "models/policy/${item}", "metrics/params.json"],
               "outs": ["metrics/eval/${item}.json"]}}})
    monkeypatch.setenv("PYTHONPATH", str(REPO))  # the params stage's script
    monkeypatch.chdir(project / "models")  # any directory inside the project
    for _ in range(2):
        result = runner.invoke(app, ["evaluate", "--agent", "dqn", "--reward", "human"],
                               terminal_width=80)
        assert result.exit_code == 0, result.output
        for header in ("seed", "success", "complete", "inform_f1", "book_rate", "turns",
                       "system_actions", "mean ± std", "0.625 ± 0.000"):
            assert header in result.output, result.output
    assert (project / "runs.txt").read_text() == "dqn-human\n"  # the second call was cached
    _one_line_error(runner.invoke(app, ["evaluate", "--agent", "wdqn", "--reward", "human"]),
                    "models/policy/wdqn-human: not trained")


# --- ad-hoc training never touches pipeline outputs ----------------------------------------------

def _write_train_table(path: Path) -> None:
    """Two human transitions (the DQN loads the table even when it does not use it)."""
    import numpy as np
    import pyarrow as pa

    from dpwa_cli.data import tables

    zero = np.zeros(392, np.uint8)
    rows = [{"dialogue_id": "H1", "turn": t, "domains": ["hotel"], "state": zero,
             "user_act": "{}", "system_act": [], "next_state": zero, "done": t == 1}
            for t in range(2)]
    table = tables.build_table(rows, {})
    tables.write(table.append_column(tables.ACTION_FIELD, pa.array([0, 1], pa.int32())), path)


@pytest.mark.slow
def test_adhoc_train_writes_outside_the_pipeline(tmp_path: Path, monkeypatch) -> None:
    """`dpwa train --seeds 7 --frames 200` in the tiny world of fixtures/tiny_world.py: the run lands in
    runs/adhoc/<pair>/seed7; models/policy and metrics/train are not created."""
    from dpwa_cli.multiwoz.goals import estimate_goal_model, save_goal_model
    from tests.fixtures.tiny_world import tiny_split, tiny_vocab

    monkeypatch.chdir(tmp_path)
    write_db(tmp_path / "data/raw/multiwoz/db")
    (tmp_path / "data/vocab").mkdir(parents=True)
    (tmp_path / "data/vocab/actions.json").write_text(json.dumps(tiny_vocab().to_json()))
    save_goal_model(estimate_goal_model(tiny_split()), tmp_path / "data/goals/corpus.json")
    _write_train_table(tmp_path / "data/vocab/train.parquet")
    p = repo_params()
    p["goals"]["model"] = "corpus"
    p["train"].update(monitor_reward=None, eval_every=100, eval_episodes=2)
    p["execution"]["workers"] = 1
    p["dqn"].update(train_iterations=5)
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(p))
    result = runner.invoke(app, ["train", "--agent", "dqn", "--reward", "human", "--seeds", "7",
                                 "--frames", "200"])
    assert result.exit_code == 0, result.output
    assert "runs/adhoc/dqn-human" in result.output and "best success" in result.output
    run = tmp_path / "runs/adhoc/dqn-human/seed7"
    assert (run / "best.pt").is_file() and (run / "curve.tsv").is_file()
    assert not (tmp_path / "models").exists() and not (tmp_path / "metrics").exists()


# --- simulate any act-level system ----------------------------------------------------------------

AGENT_MODULE = '''
from dpwa_cli.agents import load_rule


def rule():
    return load_rule("data/raw/multiwoz/db")


class Silent:
    def reset(self):
        pass

    def respond(self, user_act):
        return {"general-reqmore": [["none", "none"]]}
'''


def test_simulate_an_external_agent_in_a_world(workdir: Path, tmp_path: Path) -> None:
    assert runner.invoke(app, ["preprocess"]).exit_code == 0
    assert runner.invoke(app, ["vocab"]).exit_code == 0
    agents_dir = tmp_path / "agents_dir"
    agents_dir.mkdir()
    (agents_dir / "my_agents.py").write_text(AGENT_MODULE)
    goals = ["--goal-split", "data/raw/multiwoz/train.json.zip", "--dialogues", "12", "--json"]
    for world in ("paper", "convlab2"):
        args = [*goals, "--world", world]
        builtin = runner.invoke(app, ["simulate", "--policy", "rule", *args])
        external = runner.invoke(app, ["simulate", "--agent", "my_agents:rule",
                                       "--agent-path", str(agents_dir), *args])
        assert builtin.exit_code == 0 and external.exit_code == 0, external.output
        a, b = json.loads(builtin.output), json.loads(external.output)
        assert a["world"] == b["world"] == world and b["policy"] == "my_agents:rule"
        del a["policy"], b["policy"]
        assert a == b  # the rule system through the agent API = the session's rule policy
    silent = json.loads(runner.invoke(app, ["simulate", "--agent", "my_agents:Silent",
                                            "--agent-path", str(agents_dir), *goals]).output)
    assert silent["success"] == 0.0 and silent["world"] is None
    _one_line_error(runner.invoke(app, ["simulate", "--agent", "my_agents", *goals]),
                    "MODULE:FACTORY")
    _one_line_error(runner.invoke(app, ["simulate", "--agent", "nowhere:make", *goals]),
                    "cannot import module 'nowhere'")


def test_evaluate_world_selects_one_world() -> None:
    """`dpwa evaluate --world W` shows that world's seeds and mean; an absent world is named."""
    import pytest

    from dpwa_cli.cli import select_world
    from dpwa_cli.errors import DpwaError

    result = {"pair": "ppo-human", "per_seed": {"0": {"success": 0.7}},
              "mean": {"success": 0.7}, "std": {"success": 0.0},
              "worlds": {"paper": {"per_seed": {"0": {"success": 0.7}}, "mean": {"success": 0.7},
                                   "std": {"success": 0.0}},
                         "convlab2": {"per_seed": {"0": {"success": 0.57}},
                                      "mean": {"success": 0.57}, "std": {"success": 0.0}}}}
    chosen = select_world(result, "convlab2")
    assert chosen["mean"]["success"] == 0.57 and chosen["per_seed"]["0"]["success"] == 0.57
    assert chosen["pair"] == "ppo-human (convlab2 world)"
    with pytest.raises(DpwaError, match="--world convlab2: not in this evaluation"):
        select_world({"pair": "x", "worlds": {"paper": {}}}, "convlab2")


def test_failures_table_and_one_failed_dialogue(workdir: Path) -> None:
    """`dpwa failures` prints the random baseline's causes per world from its per-dialogue
    table, and plays its first failed dialogue again act by act with the recorded causes."""
    from dpwa_cli.failures import table
    from dpwa_cli.layout import Layout
    from dpwa_cli.multiwoz.goals import estimate_goal_model, save_goal_model
    from dpwa_cli.pipeline import evaluate
    from tests.fixtures.tiny_world import tiny_split

    assert runner.invoke(app, ["preprocess"]).exit_code == 0
    assert runner.invoke(app, ["vocab"]).exit_code == 0
    p = yaml.safe_load((workdir / "params.yaml").read_text())
    p["train"]["monitor_reward"] = None
    p["evaluate"].update(dialogues=12, worlds=["paper"])
    (workdir / "params.yaml").write_text(yaml.safe_dump(p))
    layout = Layout(workdir)
    save_goal_model(estimate_goal_model(tiny_split()), layout.goal_model("convlab1"))
    result, rows = evaluate.evaluate_baseline_dialogues(p, "random", layout)
    table.write(layout.dialogue_table("random"), rows)
    out = runner.invoke(app, ["failures", "--baseline", "random"])
    assert out.exit_code == 0, out.output
    rate = 1 - result["worlds"]["paper"]["mean"]["success"]
    assert "random: primary causes" in out.output and f"{rate:.3f}" in out.output
    first = next(r for r in sorted(rows, key=lambda r: r["goal"]) if not r["success"])
    shown = runner.invoke(app, ["failures", "--baseline", "random", "--show", "0"])
    assert shown.exit_code == 0, shown.output
    assert f"goal {first['goal']}" in shown.output and " system " in shown.output
    assert f"primary cause {first['cause']}" in shown.output
    missing = runner.invoke(app, ["failures", "--baseline", "rule"])
    assert missing.exit_code == 1 and "run `dvc repro baseline@rule`" in missing.output
    too_far = runner.invoke(app, ["failures", "--baseline", "random", "--show", "99"])
    assert too_far.exit_code == 1 and "failed dialogue" in too_far.output
