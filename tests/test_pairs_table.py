"""A pair is one row of ``pairs.yaml``: a copy of the project with one row added has the pair
everywhere a pair is named (its DVC stages, the layout, the registry and its finished config, the
CLI's choices and ``--help``, the report's name), with no other file edited."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import project_copy

REPO = Path(__file__).resolve().parents[1]

#: the added row: a new agent of an existing algorithm (WDQN whose human share decays twice as
#: slowly), with a reward model the pipeline already builds
ROW = """
  wdqn-slow-gan-vae:
    {agent: wdqn-slow, reward: gan-vae, algorithm: dqn, variant: dqn,
     settings: {warm_start: remove, expert_decay_frames: 100000}, title: WDQN_slow(GAN-VAE),
     inputs: {reward: models/reward/gan-vae-full/model.pt, start: dpwa_cli/agents/networks.py}}
"""
PAIR = "wdqn-slow-gan-vae"

#: what the project copy says about the pair, printed as JSON by a fresh interpreter
PROBE = f"""
import json
from pathlib import Path
from typer.testing import CliRunner
from dpwa_cli import layout
from dpwa_cli.agents import registry
from dpwa_cli.cli import Agent, Reward, app
from dpwa_cli.params import load
from dpwa_cli.pipeline.train import jobs_for
from dpwa_cli.report.tables import display_name

root = Path(".").resolve()
for name in layout.REWARD_MODEL_NAMES:  # the reward models it reads exist (empty stand-ins)
    path = layout.Layout(root).reward_model(name)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.touch()
job, = jobs_for(load(root / "params.yaml"), "{PAIR}", [0], layout.Layout(root))
spec = registry.validate_pair("wdqn-slow", "gan-vae")
help = CliRunner().invoke(app, ["train", "--help"], env={{"COLUMNS": "200"}}).output
print(json.dumps({{
    "layout_file": str(layout.PAIRS_FILE), "pairs": list(layout.PAIRS),
    "spec": [spec.name, spec.algorithm, spec.reward_model, spec.needs_human],
    "config": [job.config.warm_start, job.config.expert_decay_frames],
    "reward_model": str(job.inputs.reward_model.relative_to(root)),
    "agents": [a.value for a in Agent], "rewards": [r.value for r in Reward],
    "help": "wdqn-slow" in help, "title": display_name("{PAIR}"),
}}))
"""


def _run(cmd: list[str], root: Path) -> str:
    env = {"PYTHONPATH": str(root), "PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin",
           "HOME": str(root), "DVC_NO_ANALYTICS": "1"}
    done = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


@pytest.mark.slow
def test_a_row_of_pairs_yaml_is_a_pair_everywhere(tmp_path: Path) -> None:
    root = project_copy(tmp_path)
    table = root / "pairs.yaml"
    table.write_text(table.read_text(encoding="utf-8") + ROW, encoding="utf-8")
    dvc = str(Path(sys.executable).parent / "dvc")
    _run([dvc, "init", "--no-scm", "-q"], root)

    stages = _run([dvc, "stage", "list", "--name-only"], root).split()
    assert f"train@{PAIR}" in stages and f"evaluate@{PAIR}" in stages
    shown = json.loads(_run([sys.executable, "-c", PROBE], root))
    assert Path(shown["layout_file"]) == table  # the copy's table, not the repository's
    assert shown["pairs"][-1] == PAIR
    assert shown["spec"] == [PAIR, "dqn", "gan-vae", True]
    assert shown["config"] == ["remove", 100000]  # the row's settings, in the finished config
    assert shown["reward_model"] == "models/reward/gan-vae-full/model.pt"
    assert "wdqn-slow" in shown["agents"] and "gan-vae" in shown["rewards"] and shown["help"]
    assert shown["title"] == "WDQN_slow(GAN-VAE)"
