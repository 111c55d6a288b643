"""The README's vector-env lines run as written, in a tiny project (the tiny world's DB,
vocabulary and goal models): ``gym.make_vec`` gives the batched simulator, and the SB3 example
trains PPO on ``dpwa_vec_env`` (its budget capped to one rollout; nothing else changed)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def tiny_project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny world (fixtures/tiny_world.py) as a project: DB, vocabulary, every goal model."""
    from tests.helpers import write_tiny_project

    return write_tiny_project(tmp_path_factory.mktemp("readme-vec"))


def test_readme_make_vec_gives_the_batched_env(tiny_project: Path, monkeypatch) -> None:
    import gymnasium as gym

    import dpwa_cli.sim.env  # noqa: F401  (registers the env)
    from dpwa_cli.sim.vector import VectorMultiWozEnv

    calls = re.findall(r"`(gym\.make_vec\([^`]*\))`", README)
    assert len(calls) == 1, calls
    monkeypatch.chdir(tiny_project)
    venv = eval(calls[0], {"gym": gym})
    assert isinstance(venv, VectorMultiWozEnv) and venv.num_envs == 8
    obs, info = venv.reset(seed=0)
    assert obs.shape == (8, 392) and info["episode_seed"].tolist() == list(range(8))


@pytest.mark.slow
def test_readme_sb3_example_trains(tiny_project: Path, monkeypatch) -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    blocks = [b for b in re.findall(r"```python\n(.*?)```", README, flags=re.S)
              if "dpwa_vec_env(" in b]
    assert len(blocks) == 1, blocks
    learn = PPO.learn
    budgets = []

    def one_rollout(self, total_timesteps, *args, **kwargs):
        budgets.append(total_timesteps)
        return learn(self, 1, *args, **kwargs)

    monkeypatch.setattr(PPO, "learn", one_rollout)
    monkeypatch.chdir(tiny_project)
    scope: dict = {}
    exec(blocks[0], scope)
    model, env = scope["model"], scope["env"]
    assert budgets == [100_000] and env.num_envs == 8
    assert model.num_timesteps == model.n_steps * 8
    assert len(model.ep_success_buffer) > 0  # VecMonitor and is_success reach SB3's logger
