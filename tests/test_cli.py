"""The `dpwa` command line on hand-made fixtures: commands run, errors are one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from dpwa_cli.cli import app
from dpwa_cli.data.convlab import save_split
from dpwa_cli.multiwoz.actions import reference_prefix
from tests.fixtures.tiny_db import write_db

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
    p = yaml.safe_load((REPO / "params.yaml").read_text())
    p["vocab"]["size"] = len(reference_prefix()) + 2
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
    assert "val.json.zip: sha256 mismatch" in result.output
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
    assert bad.exit_code == 1 and "--policy" in bad.output
    missing = runner.invoke(app, ["simulate"])  # no goal model built in this directory
    assert missing.exit_code == 1 and "goal_model.json" in missing.output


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
