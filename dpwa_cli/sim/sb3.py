"""Stable-Baselines3 over the batched simulator: ``PPO("MlpPolicy", dpwa_vec_env(n=8, ...))``
trains on n dialogues stepped in one process (docs/design.md §2).

SB3 takes its own ``VecEnv``, not a Gymnasium vector env, so :class:`DpwaVecEnv` is a thin
adapter over :class:`~dpwa_cli.sim.vector.VectorMultiWozEnv`: no SB3 code is copied, only its
VecEnv contract met. The rows are seeded as n single envs (``seeding="envs"``), so the adapter
steps exactly as SB3's ``DummyVecEnv`` of n :class:`~dpwa_cli.sim.env.MultiWozEnv` with the same
seeds: a finished row returns the next episode's first state, its last state in
``infos[i]["terminal_observation"]``, the episode's metrics and ``is_success`` (what SB3 logs as
``rollout/success_rate``) in ``infos[i]``, and ``TimeLimit.truncated`` as SB3 defines it.
Importing this module imports stable_baselines3 (a dev dependency, ``pip install -e ".[dev]"``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from dpwa_cli.errors import DpwaError
from dpwa_cli.sim.vector import VectorMultiWozEnv


class DpwaVecEnv(VecEnv):
    """SB3's ``VecEnv`` API on one :class:`VectorMultiWozEnv` (built with ``seeding="envs"``)."""

    def __init__(self, venv: VectorMultiWozEnv) -> None:
        if venv.seeding != "envs":
            raise DpwaError("DpwaVecEnv: expected a VectorMultiWozEnv with seeding='envs' (its "
                            f"rows seeded as single envs), got seeding={venv.seeding!r}")
        self.venv = venv
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self) -> np.ndarray:
        obs, info = self.venv.reset(seed=list(self._seeds))
        self.reset_infos = [{"episode_seed": int(s)} for s in info["episode_seed"]]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise DpwaError("DpwaVecEnv.step_wait: no actions (call step_async first)")
        obs, rewards, term, trunc, infos = self.venv.step(self._actions)
        self._actions = None
        dones = term | trunc
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if "final_info" in infos:
            final, mask = infos["final_info"], infos["_final_obs"]
            for i in np.flatnonzero(mask):
                info = {k: _scalar(v[i]) for k, v in final.items()
                        if not k.startswith("_") and final[f"_{k}"][i]}
                info["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                info["terminal_observation"] = infos["final_obs"][i]
                out[i] = info
                self.reset_infos[i] = {"episode_seed": int(infos["episode_seed"][i])}
        for i in np.flatnonzero(~dones):
            out[i]["TimeLimit.truncated"] = False
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    # The per-env attribute calls SB3 makes (render_mode, wrappers); the rows share one env.
    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.venv, attr_name, None) if attr_name == "render_mode"
                else getattr(self.venv, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: Any = None,
                   **method_kwargs) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices: None | int | Iterable[int]) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)


def _scalar(v: Any) -> Any:
    """A value of an info array as the Python value a single env's info holds (the vector env's
    NaN for a metric an episode has not, such as a book rate without bookings, is None)."""
    v = v.item() if isinstance(v, np.generic) else v
    return None if isinstance(v, float) and v != v else v


def dpwa_vec_env(n: int = 8, *, seed: int | None = None, monitor: bool = True,
                 **env_kwargs: Any) -> VecEnv:
    """n MultiWOZ dialogues as one SB3 ``VecEnv`` stepped in this process: the batched simulator
    behind :class:`DpwaVecEnv`, wrapped in SB3's ``VecMonitor`` (episode returns, lengths and
    ``is_success`` for SB3's logs) unless ``monitor=False``. ``seed`` seeds the first reset
    (rows ``seed + i``, as SB3's ``VecEnv.seed``); ``env_kwargs`` are
    :class:`VectorMultiWozEnv`'s (``project=``, ``world=``, ``resources=``,
    ``success_criterion=`` ...)."""
    env: VecEnv = DpwaVecEnv(VectorMultiWozEnv(n, seeding="envs", **env_kwargs))
    if seed is not None:
        env.seed(seed)
    if monitor:
        env = VecMonitor(env, info_keywords=("is_success",))
    return env
