"""``gymnasium.make_vec("dpwa/MultiWOZ-v0", n)`` returns dpwa's batched vector env, and it steps
exactly as Gymnasium's own ``SyncVectorEnv`` of n single envs with the same seeds and same-step
autoreset (the mode the batched env declares), on the tiny world."""

from __future__ import annotations

import zlib

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from dpwa_cli.errors import DpwaError
from dpwa_cli.sim import ENV_ID
from dpwa_cli.sim.env import SimResources
from dpwa_cli.sim.vector import VectorMultiWozEnv

N = 4


def _actions(obs: np.ndarray, step: int) -> np.ndarray:
    """A deterministic 'random' policy: a hash of each row's state bits and the step."""
    return np.array([(zlib.crc32(o.tobytes()) + step) % 40 for o in obs])


def _pair(res: SimResources, **kwargs) -> tuple[gym.vector.VectorEnv, gym.vector.VectorEnv]:
    batched = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point",
                           resources=res, **kwargs)
    single = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="sync",
                          vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
                          resources=res, **kwargs)
    return batched, single


def test_installed_gymnasium_defines_same_step_autoreset() -> None:
    major, minor = (int(x) for x in gym.__version__.split(".")[:2])
    assert (major, minor) >= (1, 1)  # AutoresetMode and SyncVectorEnv(autoreset_mode=...)
    assert gym.spec(ENV_ID).vector_entry_point == "dpwa_cli.sim.vector:make_vector_env"


def test_make_vec_returns_the_batched_env(res: SimResources) -> None:
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        resources=res)
    assert isinstance(venv, VectorMultiWozEnv) and venv.num_envs == 3
    assert venv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert venv.seeding == "envs"
    # the default vectorization mode of an id with a vector entry point is that entry point
    assert isinstance(gym.make_vec(ENV_ID, num_envs=2, resources=res), VectorMultiWozEnv)


def _assert_same_infos(got: dict, want: dict, keys: tuple[str, ...]) -> None:
    for key in keys:
        assert (key in got) == (key in want), key
        if key in want:
            mask = want[f"_{key}"]
            np.testing.assert_array_equal(got[f"_{key}"], mask)
            np.testing.assert_array_equal(np.asarray(got[key])[mask], np.asarray(want[key])[mask])


@pytest.mark.parametrize("cap_truncates", [False, True], ids=["cap-terminates", "cap-truncates"])
def test_steps_exactly_as_n_single_envs(res: SimResources, cap_truncates: bool) -> None:
    batched, single = _pair(res, cap_truncates=cap_truncates, success_criterion="complete")
    obs_b, info_b = batched.reset(seed=7)
    obs_s, info_s = single.reset(seed=7)
    np.testing.assert_array_equal(obs_b, obs_s)
    assert obs_b.dtype == obs_s.dtype == np.uint8
    _assert_same_infos(info_b, info_s, ("episode_seed",))
    assert info_b["episode_seed"].tolist() == [7, 8, 9, 10]
    ends = truncations = 0
    for step in range(400):
        if step == 250:  # a reset without a seed continues every row's own generator
            obs_b, info_b = batched.reset()
            obs_s, info_s = single.reset()
            np.testing.assert_array_equal(obs_b, obs_s)
            _assert_same_infos(info_b, info_s, ("episode_seed",))
        actions = _actions(obs_s, step)
        obs_b, r_b, term_b, trunc_b, info_b = batched.step(actions)
        obs_s, r_s, term_s, trunc_s, info_s = single.step(actions)
        np.testing.assert_array_equal(obs_b, obs_s)
        np.testing.assert_array_equal(r_b, r_s)
        np.testing.assert_array_equal(term_b, term_s)
        np.testing.assert_array_equal(trunc_b, trunc_s)
        _assert_same_infos(info_b, info_s, ("episode_seed",))
        assert ("final_info" in info_b) == ("final_info" in info_s)
        if "final_info" in info_s:
            done = info_s["_final_obs"]
            np.testing.assert_array_equal(info_b["_final_obs"], done)
            np.testing.assert_array_equal(np.stack(info_b["final_obs"][done]),
                                          np.stack(info_s["final_obs"][done]))
            _assert_same_infos(info_b["final_info"], info_s["final_info"],
                               ("is_success", "episode_seed", "complete", "turns", "capped"))
            ends += int(done.sum())
            truncations += int(trunc_s.sum())
    assert ends >= 20
    assert (truncations > 0) == cap_truncates


def test_seed_lists_and_worlds(res: SimResources) -> None:
    batched, single = _pair(res, world="paper")
    obs_b, info_b = batched.reset(seed=[3, 1, 4, 1])
    obs_s, _ = single.reset(seed=[3, 1, 4, 1])
    np.testing.assert_array_equal(obs_b, obs_s)
    assert info_b["episode_seed"].tolist() == [3, 1, 4, 1]
    for step in range(60):
        actions = _actions(obs_s, step)
        obs_b, r_b, *_ = batched.step(actions)
        obs_s, r_s, *_ = single.step(actions)
        np.testing.assert_array_equal(obs_b, obs_s)
        np.testing.assert_array_equal(r_b, r_s)
    with pytest.raises(DpwaError, match="seed: expected 4 seeds"):
        batched.reset(seed=[1, 2])
    with pytest.raises(DpwaError, match="seeding: expected one of"):
        VectorMultiWozEnv(2, resources=res, seeding="rows")
