"""Gymnasium wrappers that put a frozen learned reward on any env, for outside RL frameworks.

The dpwa agents add log D in replay batches themselves; these wrappers are for users who bring
their own framework (Stable-Baselines3 and the like) and want the paper's rewards per step:

* :class:`LearnedReward`: r_GAN = r_env + log D(s, a), ``s`` the observation the action was
  taken in (``info["log_d"]`` too);
* :class:`RewardMonitor`: the reward unchanged; the episode's mean D(s, a) in the final step's
  ``info["reward_monitor"]`` (the paper's Fig. 2: a frozen reward measured on any agent's
  dialogues; ``evaluation.run_episodes`` averages it).

``model`` is a :class:`~dpwa_cli.reward.model.RewardModel` or anything with its ``d``/``log_d``
methods ((B, n) uint8 states, (B,) int64 actions -> (B,) floats). Both wrappers keep their own copy
of the last observation (envs may reuse their buffer).
"""

from __future__ import annotations

from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from dpwa_cli.errors import DpwaError


class RewardLike(Protocol):
    """What the wrappers call: RewardModel's batch interface."""

    def d(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray: ...

    def log_d(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray: ...


class _ObsKeeper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Keeps a (1, n) uint8 copy of the last observation and a (1,) action buffer.

    Records its constructor arguments, so ``gym.make(wrapped.spec)`` rebuilds the wrapper too.
    """

    def __init__(self, env: gym.Env, model: RewardLike) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, model=model)
        gym.Wrapper.__init__(self, env)
        space = env.observation_space
        if not (isinstance(space, gym.spaces.MultiBinary) and len(space.shape) == 1
                and isinstance(env.action_space, gym.spaces.Discrete)):
            raise DpwaError(f"{type(self).__name__}: expected MultiBinary(n) observations and "
                            f"Discrete(k) actions, got {space} and {env.action_space}")
        self.model = model
        self._obs = np.zeros((1, int(space.shape[0])), dtype=np.uint8)
        self._action = np.zeros(1, dtype=np.int64)
        self._ready = False

    def _keep(self, obs: np.ndarray) -> None:
        self._obs[0] = obs  # a copy into our own buffer

    def _pair(self, action: Any) -> tuple[np.ndarray, np.ndarray]:
        if not self._ready:
            raise DpwaError(f"{type(self).__name__}: step() before reset()")
        self._action[0] = int(action)
        return self._obs, self._action

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._keep(obs)
        self._ready = True
        return obs, info


class LearnedReward(_ObsKeeper):
    """Adds ``model.log_d(s, a)`` (also ``info["log_d"]``) to each step's reward."""

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        states, actions = self._pair(action)
        log_d = float(self.model.log_d(states, actions)[0])
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._keep(obs)
        info = dict(info)
        info["log_d"] = log_d
        return obs, float(reward) + log_d, terminated, truncated, info


class RewardMonitor(_ObsKeeper):
    """Leaves the reward alone; the final step's ``info["reward_monitor"]`` = mean D(s, a) of the
    episode's steps."""

    def __init__(self, env: gym.Env, model: RewardLike) -> None:
        super().__init__(env, model)
        self._sum, self._count = 0.0, 0

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        self._sum, self._count = 0.0, 0
        return super().reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        states, actions = self._pair(action)
        self._sum += float(self.model.d(states, actions)[0])
        self._count += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._keep(obs)
        if terminated or truncated:
            info = dict(info)
            info["reward_monitor"] = self._sum / self._count
        return obs, reward, terminated, truncated, info


__all__ = ["LearnedReward", "RewardLike", "RewardMonitor"]
