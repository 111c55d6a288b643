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


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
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


def test_select_and_differing_params_on_exp_show_rows() -> None:
    """The selection and the differing params, on rows of dvc.api.exp_show's shape."""
    from dpwa_cli.errors import DpwaError
    from dpwa_cli.pipeline.compare import compare_table, differing, select

    rows = [{"Experiment": None, "rev": "workspace", "typ": "baseline", "train.frames": 40000.0,
             "base.seed": 0.0, "paper.dqn-human": 0.5},
            {"Experiment": "a", "rev": "1234567", "typ": "branch_base", "train.frames": 20000.0,
             "base.seed": 0.0, "paper.dqn-human": 0.25, "convlab2.dqn-human": 0.125},
            {"Experiment": "b", "rev": "89abcde", "typ": "branch_commit",
             "train.frames": 40000.0, "base.seed": 0.0, "paper.dqn-human": "!"}]
    assert [r["rev"] for r in select(rows, [])] == ["1234567", "89abcde"]
    assert [r["rev"] for r in select(rows, ["89ab", "workspace", "a"])] == [
        "89abcde", "workspace", "1234567"]
    with pytest.raises(DpwaError, match="experiment 'c': no experiment"):
        select(rows, ["c"])
    assert differing(rows, ["train.frames", "base.seed"]) == {
        "train.frames": [40000.0, 20000.0, 40000.0]}
    table = compare_table(rows[1:], ["train.frames", "base.seed"])
    assert [c.header for c in table.columns] == ["pair", "a\npaper", "a\nconvlab2", "b\npaper",
                                                 "b\nconvlab2"]
    cells = [list(c.cells) for c in table.columns]
    assert [row[0] for row in zip(*cells, strict=True)] == ["train.frames", "dqn-human"]
    assert list(zip(*cells, strict=True))[1] == ("dqn-human", "0.250", "0.125", "—", "—")
    assert list(zip(*cells, strict=True))[0] == ("train.frames", "20,000", "", "40,000", "")
