"""pairs.yaml is checked whole before anything runs (issue 24 item 5): a duplicate row, a missing
or unknown field, a wrong type or an unknown algorithm is one line naming the file, the row and
the field, from the reader, the params stage, every `dpwa` command (``--help`` included) and DVC,
which stops at the params stage before it deletes a pair's outputs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from dpwa_cli import layout
from dpwa_cli.agents.registry import PairSpec
from dpwa_cli.errors import DpwaError
from dpwa_cli.pipeline import params as params_stage
from tests.helpers import REPO, committed, project_copy

TABLE = committed("pairs.yaml")
FIRST = """  dqn-human:
    {agent: dqn, reward: human, algorithm: dqn, variant: dqn, title: DQN(Human),
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: dpwa_cli/agents/networks.py}}
"""
#: the probe's duplicate: the same name again, training PPO (PyYAML would keep this one silently)
DUPLICATE = """  dqn-human:
    {agent: dqn, reward: human, algorithm: ppo, variant: ppo, title: DQN(Human),
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: models/pretrain}}
"""


def _table(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "pairs.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _edit(old: str, new: str) -> str:
    assert old in TABLE
    return TABLE.replace(old, new, 1)


def _refused(path: Path) -> str:
    with pytest.raises(DpwaError) as err:
        layout.read_pairs(path)
    message = str(err.value)
    assert "\n" not in message and "pairs.yaml" in message
    return message


def test_the_committed_table_passes_whole() -> None:
    rows = layout.read_pairs(REPO / "pairs.yaml")
    assert list(rows) == list(layout.PAIRS)
    for row in rows.values():
        PairSpec.of(row)


def test_a_duplicate_row_is_refused_not_kept(tmp_path: Path) -> None:
    message = _refused(_table(tmp_path, TABLE + DUPLICATE))
    assert "'dqn-human' given twice" in message and "line" in message


def test_a_duplicate_field_inside_a_row_is_refused(tmp_path: Path) -> None:
    text = _edit("variant: dqn, title: DQN(Human),", "variant: dqn, title: DQN(Human), title: X,")
    assert "'title' given twice" in _refused(_table(tmp_path, text))


@pytest.mark.parametrize(("old", "new", "expected"), [
    ("title: DQN(Human),", "", "pair dqn-human: field title: missing"),
    ("algorithm: dqn, variant: dqn, title: DQN(Human)", "algorithm: dqnx, variant: dqn, "
     "title: DQN(Human)", "pair dqn-human: field algorithm: unknown algorithm 'dqnx'"),
    ("title: DQN(Human),", "title: 3,", "pair dqn-human: field title: expected a non-empty "
     "string, got 3"),
    ("title: DQN(Human),", "title: DQN(Human), colour: red,", "pair dqn-human: unknown field "
     "'colour'"),
    ("variant: dqn, title: DQN(Human)", "variant: dqnx, title: DQN(Human)",
     "pair dqn-human: field variant: unknown params group 'dqnx'"),
    ("inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: dpwa_cli/agents/networks.py}}\n"
     "  dqn-gan-ae", "inputs: [a, b]}\n  dqn-gan-ae", "pair dqn-human: field inputs: expected"),
    ("algorithm: dqn, variant: dqn, title: DQN(Human),", "algorithm: dqn, variant: dqn, "
     "title: DQN(Human), settings: [warm_start],", "pair dqn-human: field settings: expected"),
    ("{agent: dqn, reward: human, algorithm: dqn", "{agent: Dqn, reward: human, algorithm: dqn",
     "pair dqn-human: field agent: expected lower-case words"),
])
def test_a_malformed_row_is_one_line_naming_row_and_field(tmp_path: Path, old: str, new: str,
                                                         expected: str) -> None:
    assert expected in _refused(_table(tmp_path, _edit(old, new)))


def test_a_table_that_is_not_a_mapping_of_rows_is_refused(tmp_path: Path) -> None:
    assert "top-level 'pairs' mapping" in _refused(_table(tmp_path, "pairs: [1, 2]\n"))
    assert "line" in _refused(_table(tmp_path, "pairs: {a: [\n"))


def test_a_setting_its_config_has_not_is_refused() -> None:
    row = layout.PAIR_ROWS["wdqn-human"]
    for settings, expected in (((("warm_strat", "remove"),), "'warm_strat' is not a field of "
                                "DQNConfig"),
                               ((("warm_start", 3),), "settings: warm_start: expected a str")):
        bad = layout.PairRow(row.name, row.agent, row.reward, row.algorithm, row.variant,
                             row.title, row.inputs, settings)
        with pytest.raises(DpwaError, match=expected) as err:
            PairSpec.of(bad)
        assert str(err.value).startswith("pairs.yaml: pair wdqn-human: field settings")


def test_the_params_stage_checks_the_pairs_table(tmp_path: Path) -> None:
    out = tmp_path / "params.json"
    committed_params = tmp_path / "params.yaml"
    committed_params.write_text(committed("params.yaml"), encoding="utf-8")
    bad = _table(tmp_path, _edit("algorithm: dqn, variant: dqn, title: DQN(Human)",
                                 "algorithm: dqnx, variant: dqn, title: DQN(Human)"))
    with pytest.raises(DpwaError, match="field algorithm: unknown algorithm 'dqnx'"):
        params_stage.run(committed_params, out, bad)
    assert not out.exists()  # a refused table leaves no mark
    params_stage.run(committed_params, out, _table(tmp_path, TABLE))
    assert out.exists()


def _in_copy(root: Path, *cmd: str) -> subprocess.CompletedProcess:
    env = {"PYTHONPATH": str(root), "PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin",
           "HOME": str(root), "DVC_NO_ANALYTICS": "1", "COLUMNS": "200"}
    return subprocess.run(list(cmd), cwd=root, env=env, capture_output=True, text=True,
                          timeout=300)


def _one_line(done: subprocess.CompletedProcess, expected: str) -> None:
    assert done.returncode == 1, done.stdout + done.stderr
    assert "Traceback" not in done.stderr and done.stderr.strip().count("\n") == 0, done.stderr
    assert done.stderr.startswith("error: ") and expected in done.stderr, done.stderr


@pytest.mark.slow
def test_every_command_and_stage_says_one_line_on_a_bad_table(tmp_path: Path) -> None:
    root = project_copy(tmp_path)
    (root / "pairs.yaml").write_text(_edit("title: DQN(Human),", ""), encoding="utf-8")
    expected = "pairs.yaml: pair dqn-human: field title: missing"
    for cmd in (["--help"], ["simulate", "--help"], ["train", "--agent", "dqn", "--reward",
                                                     "human"]):
        _one_line(_in_copy(root, sys.executable, "-m", "dpwa_cli.cli", *cmd), expected)
    for stage in ("params", "train", "report"):
        _one_line(_in_copy(root, sys.executable, "-m", f"stages.{stage}", "--help"), expected)


@pytest.mark.slow
def test_dvc_stops_at_the_params_stage_before_deleting_a_pairs_outputs(tmp_path: Path) -> None:
    root = project_copy(tmp_path)
    dvc = str(Path(sys.executable).parent / "dvc")
    assert _in_copy(root, dvc, "init", "--no-scm", "-q").returncode == 0
    assert _in_copy(root, dvc, "repro", "params").returncode == 0
    kept = layout.Layout(root).train_metrics("dqn-human")
    kept.parent.mkdir(parents=True)
    kept.write_text('{"seeds": {}}\n')
    (root / "pairs.yaml").write_text(_edit("algorithm: dqn, variant: dqn, title: DQN(Human)",
                                           "algorithm: dqnx, variant: dqn, title: DQN(Human)"),
                                     encoding="utf-8")
    done = _in_copy(root, dvc, "repro", "train@dqn-human")
    assert done.returncode != 0
    assert "field algorithm: unknown algorithm 'dqnx'" in done.stdout + done.stderr
    assert "Traceback" not in done.stdout + done.stderr
    assert kept.read_text() == '{"seeds": {}}\n'  # DVC never reached the train@ stage
    assert not (root / "data").exists()  # nor any stage after the params stage
