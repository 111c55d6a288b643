"""Nothing lost to a bad parameter: params.yaml is checked whole before DVC runs (and deletes the
outputs of) any stage, and before any `dpwa` command does anything, up to date or not; a failing
stage's own one-line reason reaches the user in full."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from dpwa_cli.cli import app
from tests.helpers import REPO, dvc_project, repo_params

runner = CliRunner()

#: a stand-in train and evaluate stage of dqn-human: each writes its output from its params
STAND_IN = '''
import json, pathlib, sys, yaml
kind, out = sys.argv[1], pathlib.Path(sys.argv[2])
if pathlib.Path("fail.txt").exists():
    print("error: " + pathlib.Path("fail.txt").read_text(), file=sys.stderr)
    sys.exit(1)
p = yaml.safe_load(open("params.yaml"))
v = {"success": 0.5, "complete": 0.5, "inform_f1": 0.5, "book_rate": 0.5, "turns": 9.0,
     "system_actions": 4.0}
out.parent.mkdir(parents=True, exist_ok=True)
if kind == "train":
    (out / "seed0").mkdir(parents=True, exist_ok=True)
    (out / "seed0" / "best.pt").write_text(str(p["train"]["frames"]))
else:
    out.write_text(json.dumps({"pair": "dqn-human", "dialogues": p["evaluate"]["dialogues"],
                               "per_seed": {"0": v}, "mean": v, "std": dict.fromkeys(v, 0.0)}))
'''

BAD = {
    "a typo'd key": ("train.frmaes", 100, "params.yaml: train.frmaes: unknown key (did you mean "
                                          "train.frames?)"),
    "no dialogues": ("evaluate.dialogues", 0, "params.yaml: evaluate.dialogues: expected a "
                                              "positive integer, got 0"),
    "no workers": ("execution.workers", 0, "params.yaml: execution.workers: expected a positive "
                                           "integer, got 0"),
    "epsilon rising": ("dqn.epsilon_end", 1.0, "params.yaml: dqn.epsilon_end: expected at most "
                                               "dqn.epsilon_start"),
    "a seed past torch's": ("base.seed", 2**64, "params.yaml: base.seed: expected a "
                            "non-negative integer of at most 18446744073709551613"),
}


def sha256s(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root``'s outputs (metrics/, models/)."""
    return {str(f.relative_to(root)): hashlib.sha256(f.read_bytes()).hexdigest()
            for d in ("metrics", "models") for f in sorted((root / d).rglob("*")) if f.is_file()}


def make_project(root: Path) -> Path:
    """A DVC project: the real params stage, then stand-in train@dqn-human and evaluate@dqn-human
    stages (as dvc.yaml's: each depends on the params stage's mark); already run once."""
    root.mkdir()
    (root / "stand_in.py").write_text(STAND_IN)
    mark = "metrics/params.json"
    dvc_project(root, {
        "train": {"foreach": ["dqn-human"], "do": {
            "cmd": "python stand_in.py train models/policy/${item}",
            "deps": ["stand_in.py", mark], "params": ["train.frames"],
            "outs": [{"models/policy/${item}": {"persist": True}}]}},
        "evaluate": {"foreach": ["dqn-human"], "do": {
            "cmd": "python stand_in.py eval metrics/eval/${item}.json",
            "deps": ["stand_in.py", mark, "models/policy/${item}"],
            "params": ["evaluate"], "outs": ["metrics/eval/${item}.json"]}},
    })
    assert dvc(root, "repro").returncode == 0
    return root


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """One project for the refusals (a refused file changes nothing, which each test checks)."""
    return make_project(tmp_path_factory.mktemp("refusals") / "project")


@pytest.fixture()
def shared(built: Path, monkeypatch) -> Path:
    """:func:`built`, its committed params back in place, as the working directory."""
    (built / "params.yaml").write_text(yaml.safe_dump(repo_params()))
    monkeypatch.setenv("PYTHONPATH", str(REPO))
    monkeypatch.chdir(built)
    return built


@pytest.fixture()
def project(tmp_path: Path, monkeypatch) -> Path:
    """A fresh project of its own (for the tests that re-run a stage), as the working directory."""
    root = make_project(tmp_path / "project")
    monkeypatch.setenv("PYTHONPATH", str(REPO))
    monkeypatch.chdir(root)
    return root


def dvc(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dvc", *args], cwd=root, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=300)


def set_param(root: Path, key: str, value) -> None:
    p = yaml.safe_load((root / "params.yaml").read_text())
    group, name = key.split(".")
    p[group][name] = value
    (root / "params.yaml").write_text(yaml.safe_dump(p))


def one_line(result, expected: str) -> str:
    assert result.exit_code == 1, result.output
    text = result.output.strip()
    assert "\n" not in text and "Traceback" not in text, text
    assert expected in text, text
    return text


# --- the params stage ------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("case", list(BAD))
def test_dvc_repro_refuses_a_bad_file_before_any_stage_runs(shared: Path, case: str) -> None:
    key, value, message = BAD[case]
    before = sha256s(shared)
    set_param(shared, key, value)
    done = dvc(shared, "repro")
    assert done.returncode != 0
    assert f"error: {message}" in done.stderr + done.stdout
    assert "Running stage 'evaluate@dqn-human'" not in done.stdout
    assert sha256s(shared) == before  # the eval file and the mark: byte for byte


@pytest.mark.slow
def test_a_valid_edit_reruns_only_the_stages_that_read_it(project: Path) -> None:
    mark = (project / "metrics/params.json").read_bytes()
    set_param(project, "evaluate.dialogues", 7)
    done = dvc(project, "repro")
    assert done.returncode == 0, done.stderr
    assert "Running stage 'train@dqn-human'" not in done.stdout  # its params did not change
    assert (project / "metrics/params.json").read_bytes() == mark
    assert json.loads((project / "metrics/eval/dqn-human.json").read_text())["dialogues"] == 7


@pytest.mark.slow
def test_a_deleted_eval_file_comes_back_from_the_cache(project: Path) -> None:
    before = sha256s(project)
    (project / "metrics/eval/dqn-human.json").unlink()
    assert dvc(project, "checkout").returncode == 0
    assert sha256s(project) == before


# --- dpwa commands check first -----------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("case", list(BAD))
@pytest.mark.parametrize("command", [["train", "--agent", "dqn", "--reward", "human"],
                                     ["evaluate", "--agent", "dqn", "--reward", "human"],
                                     ["report"], ["simulate", "--dialogues", "1"]])
def test_every_command_refuses_a_bad_file_up_to_date_or_not(shared: Path, case: str,
                                                             command: list[str]) -> None:
    key, value, message = BAD[case]
    before = sha256s(shared)
    set_param(shared, key, value)
    one_line(runner.invoke(app, command), f"error: {message}")
    assert sha256s(shared) == before


@pytest.mark.slow
@pytest.mark.parametrize("command", [["train", "--agent", "dqn", "--reward", "human"],
                                     ["evaluate", "--agent", "dqn", "--reward", "human"]])
def test_an_empty_params_file_is_named_and_nothing_is_deleted(shared: Path,
                                                              command: list[str]) -> None:
    before = sha256s(shared)
    (shared / "params.yaml").write_text("")
    text = one_line(runner.invoke(app, command), "params.yaml: empty (expected the parameter "
                                                 "groups")
    assert "Could not find" not in text
    assert sha256s(shared) == before


@pytest.mark.slow
def test_a_missing_pipeline_key_is_named_before_dvc_runs(shared: Path) -> None:
    p = repo_params()
    del p["evaluate"]
    (shared / "params.yaml").write_text(yaml.safe_dump(p))
    before = sha256s(shared)
    one_line(runner.invoke(app, ["evaluate", "--agent", "dqn", "--reward", "human"]),
             "error: params.yaml: evaluate: missing (a stage of dvc.yaml reads it)")
    assert sha256s(shared) == before


# --- the stage's own reason, in full ---------------------------------------------------------

@pytest.mark.slow
def test_a_failing_stage_shows_its_own_error(project: Path) -> None:
    (project / "fail.txt").write_text("models/policy/dqn-human/seed0/best.pt: corrupt checkpoint")
    set_param(project, "evaluate.dialogues", 9)  # re-run it
    text = one_line(runner.invoke(app, ["evaluate", "--agent", "dqn", "--reward", "human"]),
                    "error: dvc repro evaluate@dqn-human failed: stage evaluate@dqn-human: "
                    "models/policy/dqn-human/seed0/best.pt: corrupt checkpoint")
    assert "exited with 1" not in text


@pytest.mark.slow
def test_dvc_lock_message_is_shown_in_full(project: Path) -> None:
    """A stage whose output another DVC process holds: DVC's whole message (who blocks it)."""
    out = project / "metrics/eval/dqn-human.json"
    lock = {"write": {str(out): {"pid": os.getpid(), "cmd": "dvc repro elsewhere"}}, "read": {}}
    (project / ".dvc/tmp/rwlock").write_text(json.dumps(lock))
    set_param(project, "evaluate.dialogues", 9)  # re-run it
    text = one_line(runner.invoke(app, ["evaluate", "--agent", "dqn", "--reward", "human"]),
                    "is being blocked by:")
    assert f"(PID {os.getpid()}): dvc repro elsewhere" in text
    assert "If there are no processes with such PIDs" in text


# --- DVC paths that skip the params stage ------------------------------------------------------

#: the two probes of issue 24 item 1: (stage, refused key and value, the stage's one line)
SKIPPED_CHECK = {
    "report": ("base.profile", "", "params.yaml: base.profile: expected"),
    "transfer": ("base.seed", -1, "params.yaml: base.seed: expected"),
}


def real_stage_project(root: Path) -> Path:
    """A DVC project holding the repository's own ``report`` and ``transfer`` stages (as
    dvc.yaml defines them, outputs and all) and their code; every input a placeholder and every
    output an earlier run's stand-in. A stage that runs refuses its params before reading any
    input, so the placeholders are never read."""
    spec = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    dvc_project(root, {name: spec[name] for name in SKIPPED_CHECK})
    ignore = shutil.ignore_patterns("__pycache__", "*.so", "*.pyc")
    for code in ("stages", "dpwa_cli"):
        shutil.copytree(REPO / code, root / code, ignore=ignore)
    shutil.copy(REPO / "pairs.yaml", root / "pairs.yaml")
    for name in SKIPPED_CHECK:
        for dep in spec[name]["deps"]:
            path = root / dep
            if not path.exists():
                path.parent.mkdir(parents=True, exist_ok=True)
                (path.mkdir() if not Path(dep).suffix else path.write_text("{}\n"))
                if path.is_dir():
                    (path / "placeholder.json").write_text("{}\n")
        for entry in spec[name].get("outs", []) + spec[name].get("metrics", []):
            out = root / next(iter(entry))
            if out.exists() and out.is_file():
                continue
            if out.suffix:
                out.parent.mkdir(parents=True, exist_ok=True)
                out.write_text(f"{out.name} of an earlier run\n")
            else:
                out.mkdir(parents=True, exist_ok=True)
                (out / "kept.txt").write_text(f"{out.name} of an earlier run\n")
    return root


def every_file(root: Path, under: tuple[str, ...]) -> dict[str, str]:
    return {str(f.relative_to(root)): hashlib.sha256(f.read_bytes()).hexdigest()
            for d in under for f in sorted((root / d).rglob("*")) if f.is_file()}


@pytest.mark.slow
@pytest.mark.parametrize("stage", list(SKIPPED_CHECK))
def test_a_refused_value_deletes_nothing_on_a_path_that_skips_the_params_stage(
        tmp_path: Path, stage: str) -> None:
    """Issue 24's probes: ``dvc repro --single-item report`` with ``base.profile: ""`` and
    ``--single-item transfer`` with ``base.seed: -1`` skip the params stage; DVC deletes no
    output before the stage runs (each is ``persist: true``), and the stage's refusal is one
    line naming the key."""
    root = real_stage_project(tmp_path / "project")
    key, value, message = SKIPPED_CHECK[stage]
    before = every_file(root, ("reports", "metrics"))
    set_param(root, key, value)
    done = dvc(root, "repro", "--single-item", stage)
    assert done.returncode != 0
    lines = [ln for ln in done.stderr.splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1 and message in lines[0], done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert every_file(root, ("reports", "metrics")) == before
    again = dvc(root, "repro", "--downstream", stage)
    assert again.returncode != 0 and every_file(root, ("reports", "metrics")) == before
