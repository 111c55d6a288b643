"""Every `dpwa ...` line in README.md's code blocks parses against the real command line (the
command exists, its options and choices are accepted), and is run: in a tiny project when it
needs no trained artifacts (simulation), else as `--help`. New README lines are picked up
automatically."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from dpwa_cli.cli import app

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
#: commands run for real in the tiny project (they read only the DB, vocabulary and goal model)
RUNNABLE = {"simulate", "synth"}
runner = CliRunner()


def code_lines(text: str) -> list[str]:
    """The lines of the fenced code blocks, stripped, ``$`` prompts removed and backslash
    continuations joined."""
    lines, in_block, pending = [], False, ""
    for raw in text.splitlines():
        if raw.lstrip().startswith("```"):
            in_block = not in_block
            continue
        if not in_block:
            continue
        line = pending + raw.strip()
        pending = ""
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        lines.append(re.sub(r"^\$\s*", "", line))
    return lines


def readme_commands(text: str) -> list[str]:
    """The `dpwa ...` command lines of the fenced code blocks (trailing comments removed)."""
    return [" ".join(shlex.split(line, comments=True)) for line in code_lines(text)
            if line.startswith("dpwa ")]


COMMANDS = readme_commands(README.read_text())


def _resolve(args: list[str]) -> tuple[list[str], object, list[str]]:
    """(sub-command path, the click command, its own arguments) of a `dpwa` argument list."""
    command = typer.main.get_command(app)
    path: list[str] = []
    ctx = command.make_context("dpwa", list(args), resilient_parsing=True)
    rest = list(args)
    while hasattr(command, "resolve_command"):  # a group (typer's own click)
        name, sub, rest = command.resolve_command(ctx, rest)
        assert sub is not None, f"dpwa {' '.join(args)}: no command {name!r}"
        path.append(name)
        command = sub
        ctx = command.make_context(name, list(rest), parent=ctx, resilient_parsing=True)
    return path, command, rest


def test_the_readme_has_dpwa_commands() -> None:
    assert len(COMMANDS) >= 5
    assert any(c.startswith("dpwa reward score") for c in COMMANDS)
    assert readme_commands("```bash\n$ dpwa chat --seed 1  # hi\n```\ndpwa no\n") == [
        "dpwa chat --seed 1"]


@pytest.mark.parametrize("line", COMMANDS)
def test_readme_command_parses_and_has_help(line: str) -> None:
    args = shlex.split(line)[1:]
    path, command, rest = _resolve(args)
    command.make_context(path[-1], list(rest))  # every option and choice is accepted
    result = runner.invoke(app, [*path, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage:" in result.output


@pytest.fixture(scope="module")
def tiny_project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny world (fixtures/tiny_world.py) as a project: DB, vocabulary, every goal model."""
    from tests.helpers import write_tiny_project

    return write_tiny_project(tmp_path_factory.mktemp("readme"))


def test_readme_gym_make_line_runs(tiny_project: Path, monkeypatch) -> None:
    """The README's ``gym.make("dpwa/MultiWOZ-v0", ...)`` line builds the env from the project it
    is run in (its DB, vocabulary and the world's goal model), and the env plays."""
    import gymnasium as gym

    import dpwa_cli.sim.env  # noqa: F401  (registers the env)

    lines = [ln.strip() for ln in README.read_text().splitlines()
             if ln.strip().startswith('env = gym.make("dpwa/MultiWOZ-v0"')]
    assert len(lines) == 1, lines
    monkeypatch.chdir(tiny_project)
    scope: dict = {"gym": gym}
    exec(lines[0].split("  #")[0], scope)
    env = scope["env"]
    obs, info = env.reset(seed=0)
    assert obs.shape == (392,) and obs.any() and info["episode_seed"] == 0
    assert env.unwrapped.resources.world.name == "paper"
    env.close()


@pytest.mark.parametrize("line", [c for c in COMMANDS if c.split()[1] in RUNNABLE])
def test_readme_simulation_commands_run(line: str, tiny_project: Path, monkeypatch) -> None:
    monkeypatch.chdir(tiny_project)
    monkeypatch.setenv("DPWA_DB_DIR", str(tiny_project / "data/raw/multiwoz/db"))
    args = shlex.split(line)[1:]
    if args[0] == "synth":
        args += ["--out", str(tiny_project / "synth.json.zip")]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    if "--json" in args:
        metrics = json.loads(result.output)
        assert 0.0 <= metrics["success"] <= 1.0 and metrics["dialogues"] > 0


def readme_exp_runs(text: str) -> list[list[str]]:
    """The arguments after ``dvc exp run`` of every such command in the README's code blocks
    (also when it follows ``&&`` in a set-up line)."""
    return [words[3:] for line in code_lines(text) for part in line.split("&&")
            if (words := shlex.split(part, comments=True))[:3] == ["dvc", "exp", "run"]]


EXP_RUNS = readme_exp_runs(README.read_text())


def test_the_readme_has_its_profiles_exp_runs() -> None:
    profiles = {a.split("=", 1)[1] for args in EXP_RUNS for a in args if a.startswith("base.")}
    assert {"quick", "converged"} <= profiles


@pytest.mark.parametrize("args", EXP_RUNS, ids=[" ".join(a) for a in EXP_RUNS])
def test_readme_exp_run_sets_valid_params(args: list[str]) -> None:
    """Each ``-S key=value`` of a README ``dvc exp run``, applied as DVC applies it (the value read
    as YAML) to the repository's params.yaml, passes the schema; each target names a stage."""
    import yaml

    from dpwa_cli import params
    from dpwa_cli.params_schema import validate
    from tests.helpers import repo_params

    p = repo_params()
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    words = iter(args)
    for word in words:
        if word == "-S":
            key, value = next(words).split("=", 1)
            params.set_dotted(p, key, yaml.safe_load(value))
        else:
            assert not word.startswith("-"), f"unexpected option {word}"
            name, _, item = word.partition("@")
            assert name in stages, word
            if item:
                assert item in stages[name]["foreach"], word
    validate(p)
