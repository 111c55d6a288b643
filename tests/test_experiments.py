"""A parameter study as a reader sees it, in a real git + DVC project (tmp_path): the report's
headline file (success by world and pair, reports/headline.json) is the one declared metrics
file, the README's ``dvc exp show`` recipe prints no "…" at 120 columns, and ``dpwa compare``
puts two experiments that differ in one parameter side by side, read through dvc.api.exp_show.
The project's one stage writes the headline with the report's own functions from numbers that
depend on ``train.frames`` (no training: DVC and the table are what is tested)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from dpwa_cli.cli import app
from dpwa_cli.layout import BASELINES, PAIRS
from tests.helpers import REPO, repo_params

pytestmark = pytest.mark.slow
README = (REPO / "README.md").read_text()
NAMES = [*PAIRS, *BASELINES]

#: the stand-in's success of the i-th name at ``frames`` (the stage and the tests share it)
SUCCESS = """
def success(frames, i, world):
    return round(0.1 + frames / 200_000 + i / 100 - (0.05 if world == "convlab2" else 0.0), 4)
"""
_scope: dict = {}
exec(SUCCESS, _scope)
success = _scope["success"]
STAGE = '''"""Stand-in report stage: per-pair files whose success depends on train.frames."""
import yaml
from pathlib import Path
from dpwa_cli import metrics
from dpwa_cli.layout import BASELINES, PAIRS
from dpwa_cli.report.results import headline
''' + SUCCESS + '''
frames = yaml.safe_load(Path("params.yaml").read_text())["train"]["frames"]
files = {name: {"success_paper": success(frames, i, "paper"),
                "success_convlab2": success(frames, i, "convlab2"), "turns": 10.0}
         for i, name in enumerate([*PAIRS, *BASELINES])}
metrics.write("reports/headline.json", headline(files))
'''


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(REPO), "DVC_NO_ANALYTICS": "1", "COLUMNS": "120",
            "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
            "GIT_COMMITTER_EMAIL": "t@t"}


def _run(root: Path, *args: str) -> str:
    result = subprocess.run(list(args), cwd=root, env=_env(), capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A git + DVC project with the committed params.yaml and two experiments: train.frames
    20000 and 40000."""
    root = tmp_path_factory.mktemp("study")
    (root / "params.yaml").write_text(yaml.safe_dump(repo_params()))
    (root / "make_headline.py").write_text(STAGE)
    (root / "dvc.yaml").write_text(yaml.safe_dump({
        "stages": {"report": {"cmd": f"{sys.executable} make_headline.py",
                              "deps": ["make_headline.py"], "params": ["train.frames"],
                              "metrics": [{"reports/headline.json": {"cache": False}}]}}}))
    (root / "reports").mkdir()
    _run(root, "git", "init", "-q")
    _run(root, sys.executable, "-m", "dvc", "init", "-q")
    _run(root, "git", "add", "-A")
    _run(root, "git", "commit", "-qm", "study")
    for frames in (20000, 40000):
        _run(root, sys.executable, "-m", "dvc", "exp", "run", "-q", "-n",
             f"frames-{frames // 1000}k", "-S", f"train.frames={frames}")
    return root


def _recipe() -> list[str]:
    lines = [ln.strip() for ln in README.splitlines() if ln.strip().startswith("dvc exp show")]
    assert len(lines) == 1, lines
    return shlex.split(lines[0])


def test_the_readme_recipe_prints_no_ellipsis_at_120_columns(study: Path) -> None:
    out = _run(study, sys.executable, "-m", "dvc", *_recipe()[1:], "--no-pager")
    assert "…" not in out, out
    assert max(len(line) for line in out.splitlines()) <= 120
    header = next(line for line in out.splitlines() if "Experiment" in line).split()
    assert header[0] == "Experiment" and set(header[1:]) == {
        "train.frames", "paper.dqn-gan-vae", "paper.wdqn-gan-vae", "paper.ppo-gan-vae"}
    i = NAMES.index("wdqn-gan-vae")
    for name, frames in (("frames-20k", 20000), ("frames-40k", 40000)):
        row = next(line for line in out.splitlines() if f"[{name}]" in line)
        assert f"{frames}" in row and f"{success(frames, i, 'paper'):g}" in row, row


def test_compare_puts_the_experiments_side_by_side(study: Path, monkeypatch) -> None:
    monkeypatch.chdir(study)
    result = CliRunner().invoke(app, ["compare", "frames-20k", "frames-40k"],
                                terminal_width=200, env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    cells = [[c.strip() for c in re.split(r"[│┃]", ln)[1:-1]] for ln in lines if "│" in ln]
    rows = {c[0]: c[1:] for c in cells if c and c[0]}
    assert rows["train.frames"] == ["20,000", "", "40,000", ""]
    assert len(rows) == 1 + len(NAMES)  # the one differing param, then every pair and baseline
    for i, name in enumerate(NAMES):
        assert rows[name] == [f"{success(f, i, w):.3f}" for f in (20000, 40000)
                              for w in ("paper", "convlab2")], name
    header = " ".join(ln for ln in lines if "┃" in ln)
    assert "frames-20k" in header and "frames-40k" in header and "convlab2" in header


def test_compare_without_names_takes_every_experiment_and_refuses_unknown(study: Path,
                                                                         monkeypatch) -> None:
    monkeypatch.chdir(study)
    result = CliRunner().invoke(app, ["compare"], terminal_width=200)
    assert result.exit_code == 0 and "frames-20k" in result.output and \
        "frames-40k" in result.output, result.output
    result = CliRunner().invoke(app, ["compare", "frames-80k"])
    assert result.exit_code == 1
    assert result.output.count("\n") == 1 and "experiment 'frames-80k': no experiment" in \
        result.output, result.output


def test_the_report_declares_only_the_headline_as_metrics() -> None:
    dvc = yaml.safe_load((REPO / "dvc.yaml").read_text())
    assert dvc["metrics"] == ["reports/headline.json"]
    declared = [next(iter(m)) if isinstance(m, dict) else m
                for m in dvc["stages"]["report"]["metrics"]]
    assert declared == ["reports/headline.json"]
