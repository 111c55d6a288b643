"""Reward wrappers: LearnedReward adds log D of the pre-step state, RewardMonitor reports mean D at
the episode end, both copy the observation, both pass gymnasium's env checker."""

from __future__ import annotations

import warnings
import zlib

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from dpwa_cli.agents.evaluation import INFO_KEYS, run_episodes
from dpwa_cli.errors import DpwaError
from dpwa_cli.reward.wrappers import LearnedReward, RewardMonitor
from dpwa_cli.sim import ENV_ID
from dpwa_cli.sim.env import MultiWozEnv, SimResources
from tests.fixtures.toy import FakeReward, fake_d


def _policy(obs: np.ndarray, n: int = 150) -> int:
    return zlib.crc32(obs.tobytes()) % n


def _episode(env: gym.Env, seed: int) -> list[tuple]:
    """(obs before, action, reward, done, info) per step of a hash-policy episode."""
    obs, _ = env.reset(seed=seed)
    out, done = [], False
    while not done:
        a = _policy(obs)
        nxt, r, term, trunc, info = env.step(a)
        done = term or trunc
        out.append((obs.copy(), a, r, done, info))
        obs = nxt
    return out


def test_learned_reward_adds_log_d_of_the_state_acted_in(res: SimResources) -> None:
    model = FakeReward()
    wrapped = LearnedReward(MultiWozEnv(resources=res), model)
    base = MultiWozEnv(resources=res)
    for seed in range(5):
        got, want = _episode(wrapped, seed), _episode(base, seed)
        assert len(got) == len(want)
        for (obs, a, r, done, info), (obs0, a0, r0, done0, info0) in zip(got, want, strict=True):
            assert np.array_equal(obs, obs0) and a == a0 and done == done0
            log_d = float(np.log(fake_d(obs[None], np.array([a]))[0]))
            assert info["log_d"] == pytest.approx(log_d)
            assert r == pytest.approx(r0 + log_d) and isinstance(r, float)
            assert {k: v for k, v in info.items() if k != "log_d"} == info0
            assert "log_d" not in info0  # the env's own info is not modified


class BufferEnv(gym.Env):
    """Returns the same observation buffer every time, overwritten in place."""

    observation_space = gym.spaces.MultiBinary(4)
    action_space = gym.spaces.Discrete(3)

    def __init__(self) -> None:
        self.buf = np.zeros(4, dtype=np.uint8)
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.buf[:] = (1, 0, 0, 0)
        return self.buf, {}

    def step(self, action):
        self.t += 1
        self.buf[:] = np.roll(self.buf, 1)
        return self.buf, -1.0, self.t >= 3, False, {}


@pytest.mark.parametrize("wrapper", [LearnedReward, RewardMonitor])
def test_wrappers_copy_the_observation(wrapper) -> None:
    model = FakeReward()
    env = wrapper(BufferEnv(), model)
    env.reset(seed=0)
    done, expected = False, []
    state = np.array([1, 0, 0, 0], dtype=np.uint8)
    while not done:
        expected.append(state.copy())
        _, _, term, trunc, info = env.step(1)
        state = np.roll(state, 1)
        done = term or trunc
    assert [s[0].tolist() for s, _ in model.calls] == [e.tolist() for e in expected]
    assert all(a.tolist() == [1] for _, a in model.calls)


def test_reward_monitor_reports_mean_d_and_keeps_the_reward(res: SimResources) -> None:
    wrapped = RewardMonitor(MultiWozEnv(resources=res), FakeReward())
    base = MultiWozEnv(resources=res)
    for seed in range(5):
        got, want = _episode(wrapped, seed), _episode(base, seed)
        ds = [float(fake_d(obs[None], np.array([a]))[0]) for obs, a, *_ in got]
        for (_, _, r, done, info), (_, _, r0, _, info0) in zip(got, want, strict=True):
            assert r == r0
            if done:
                assert info["reward_monitor"] == pytest.approx(np.mean(ds))
                assert {k: v for k, v in info.items() if k != "reward_monitor"} == info0
            else:
                assert "reward_monitor" not in info


def test_evaluation_averages_the_monitor(res: SimResources) -> None:
    assert "reward_monitor" in INFO_KEYS
    seeds = [0, 1, 2]
    plain = run_episodes(_policy, MultiWozEnv(resources=res), seeds)
    assert plain["reward_monitor"] is None
    monitored = run_episodes(_policy, RewardMonitor(MultiWozEnv(resources=res), FakeReward()),
                             seeds)
    per_episode = []
    env = RewardMonitor(MultiWozEnv(resources=res), FakeReward())
    for s in seeds:
        per_episode.append(_episode(env, s)[-1][4]["reward_monitor"])
    assert monitored["reward_monitor"] == pytest.approx(np.mean(per_episode))
    assert {k: v for k, v in monitored.items() if k != "reward_monitor"} == {
        k: v for k, v in plain.items() if k != "reward_monitor"}


@pytest.mark.parametrize("wrapper", [LearnedReward, RewardMonitor])
def test_check_env_on_the_wrapped_env(res: SimResources, wrapper) -> None:
    env = wrapper(gym.make(ENV_ID, resources=res), FakeReward())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # the checker's notice that it was given a wrapper is expected; nothing else
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")
        check_env(env)


def test_wrapper_errors(res: SimResources) -> None:
    env = LearnedReward(MultiWozEnv(resources=res), FakeReward())
    with pytest.raises(DpwaError, match="step\\(\\) before reset\\(\\)"):
        env.step(0)

    class BoxEnv(BufferEnv):
        observation_space = gym.spaces.Box(0.0, 1.0, (4,))

    with pytest.raises(DpwaError, match="^RewardMonitor: expected MultiBinary"):
        RewardMonitor(BoxEnv(), FakeReward())
