"""SB3 on the batched simulator (dpwa_cli/sim/sb3.py): the adapter steps exactly as SB3's own
``DummyVecEnv`` of single envs with the same seeds, and PPO trains on it in one process, to the
same parameters as on that ``DummyVecEnv``. Tiny world (tests/fixtures/tiny_world.py)."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from dpwa_cli.sim.env import MultiWozEnv, SimResources

sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor  # noqa: E402

from dpwa_cli.sim.sb3 import DpwaVecEnv, dpwa_vec_env  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_thread")
N = 4
INFO_KEYS = ("is_success", "complete", "success", "turns", "capped", "episode_seed",
             "TimeLimit.truncated")


def _dummy(res: SimResources, **kwargs) -> DummyVecEnv:
    return DummyVecEnv([lambda: MultiWozEnv(resources=res, **kwargs) for _ in range(N)])


@pytest.mark.parametrize("cap_truncates", [False, True], ids=["cap-terminates", "cap-truncates"])
def test_adapter_steps_as_dummy_vec_env(res: SimResources, cap_truncates: bool) -> None:
    ours = dpwa_vec_env(N, seed=3, monitor=False, resources=res, cap_truncates=cap_truncates)
    theirs = _dummy(res, cap_truncates=cap_truncates)
    theirs.seed(3)
    assert isinstance(ours, DpwaVecEnv) and ours.num_envs == N
    assert ours.observation_space == theirs.observation_space
    assert ours.action_space == theirs.action_space
    obs_a, obs_b = ours.reset(), theirs.reset()
    np.testing.assert_array_equal(obs_a, obs_b)
    assert ours.reset_infos == theirs.reset_infos
    ends = truncated = 0
    for step in range(300):
        actions = np.array([(zlib.crc32(o.tobytes()) + step) % 40 for o in obs_b])
        obs_a, r_a, d_a, info_a = ours.step(actions)
        obs_b, r_b, d_b, info_b = theirs.step(actions)
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(r_a, r_b)
        np.testing.assert_array_equal(d_a, d_b)
        for i in range(N):
            assert {k: info_a[i].get(k) for k in INFO_KEYS} == \
                {k: info_b[i].get(k) for k in INFO_KEYS}
            assert ("terminal_observation" in info_a[i]) == bool(d_b[i])
            if d_b[i]:
                np.testing.assert_array_equal(info_a[i]["terminal_observation"],
                                              info_b[i]["terminal_observation"])
                ends += 1
                truncated += info_b[i]["TimeLimit.truncated"]
        assert ours.reset_infos == theirs.reset_infos
    assert ends >= 20 and (truncated > 0) == cap_truncates


def _ppo(env, seed: int = 0):
    return sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=2, seed=seed,
                   policy_kwargs={"net_arch": [32]}, device="cpu")


@pytest.mark.slow
def test_ppo_trains_on_the_adapter_as_on_dummy_vec_env(res: SimResources) -> None:
    steps = 64 * N * 3
    ours = _ppo(dpwa_vec_env(N, resources=res)).learn(total_timesteps=steps)
    assert ours.num_timesteps == steps
    successes = list(ours.ep_success_buffer)
    assert successes and all(isinstance(s, bool | np.bool_) for s in successes)
    assert [e["is_success"] for e in ours.ep_info_buffer] == successes
    theirs = _ppo(VecMonitor(_dummy(res), info_keywords=("is_success",)))
    theirs.learn(total_timesteps=steps)
    assert [e["r"] for e in ours.ep_info_buffer] == [e["r"] for e in theirs.ep_info_buffer]
    for a, b in zip(ours.policy.parameters(), theirs.policy.parameters(), strict=True):
        assert bool((a == b).all())
