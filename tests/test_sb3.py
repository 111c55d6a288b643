"""Stable-Baselines3 on ``dpwa/MultiWOZ-v0``: SB3's env checker passes, DQN and PPO train a few
thousand steps (with r_Human and with the learned-reward wrapper), and SB3's success logging
reads ``info["is_success"]``. Uses the tiny world of fixtures/tiny_world.py (no pipeline artifacts)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

from dpwa_cli.reward.wrappers import LearnedReward
from dpwa_cli.sim import ENV_ID
from dpwa_cli.sim.env import SimResources
from tests.fixtures.toy import FakeReward

sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("one_thread")]
STEPS = 2000


def _env(res: SimResources, learned: bool) -> gym.Env:
    env = gym.make(ENV_ID, resources=res)
    if learned:
        env = LearnedReward(env, FakeReward())
    return Monitor(env, info_keywords=("is_success",))


def test_sb3_check_env_passes(res: SimResources) -> None:
    env = gym.make(ENV_ID, resources=res)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any SB3 checker warning fails the test
        check_env(env)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == env.observation_space.dtype == np.uint8


def test_is_success_at_episode_end_only(res: SimResources) -> None:
    env = gym.make(ENV_ID, resources=res, success_criterion="complete")
    env.reset(seed=3)
    done, steps = False, 0
    while not done:
        _, r, term, trunc, info = env.step(steps % 7)
        done, steps = term or trunc, steps + 1
        assert ("is_success" in info) == done
    assert info["is_success"] is info["complete"] and r == (80.0 if info["complete"] else -40.0)


def _check_success_logging(model, steps: int) -> None:
    """SB3's success buffer is filled from info["is_success"]; Monitor's episodes carry it too."""
    successes = list(model.ep_success_buffer)
    episodes = list(model.ep_info_buffer)
    assert successes and len(successes) == len(episodes)
    assert all(isinstance(s, (bool, np.bool_)) for s in successes)
    assert [e["is_success"] for e in episodes] == successes
    assert sum(e["l"] for e in episodes) <= steps + 20


@pytest.mark.parametrize("learned", [False, True], ids=["human", "learned"])
def test_dqn_trains(res: SimResources, learned: bool) -> None:
    env = _env(res, learned)
    model = sb3.DQN("MlpPolicy", env, learning_starts=200, buffer_size=STEPS, batch_size=32,
                    train_freq=4, target_update_interval=250, policy_kwargs={"net_arch": [32]},
                    seed=0, device="cpu")
    model.learn(total_timesteps=STEPS)
    assert model.num_timesteps == STEPS
    _check_success_logging(model, STEPS)
    returns = [e["r"] for e in model.ep_info_buffer]
    # r_Human returns are integers; the learned reward adds log D of every step
    assert any(r != round(r) for r in returns) == learned


@pytest.mark.parametrize("learned", [False, True], ids=["human", "learned"])
def test_ppo_trains(res: SimResources, learned: bool) -> None:
    env = _env(res, learned)
    model = sb3.PPO("MlpPolicy", env, n_steps=500, batch_size=100, n_epochs=2,
                    policy_kwargs={"net_arch": [32]}, seed=0, device="cpu")
    model.learn(total_timesteps=STEPS)
    assert model.num_timesteps == STEPS
    _check_success_logging(model, STEPS)
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert 0 <= int(action) < env.action_space.n
