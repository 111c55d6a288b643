"""Which goals an agent trains and is evaluated on, the resumable training episode stream, and the
evaluation loop.

Goal seeds (every ``env.reset(seed=...)`` the agents make) come from three disjoint ranges:

* training episodes: ``train_goal_seed(run_seed, k)`` in ``[10**7, 2**31)``, a pure function of the
  run seed and the episode number (so resuming needs only the episode counter); the expert
  memory's rule-policy episodes (``expert_goal_seed``) draw from the same range, on a stream of
  their own;
* evaluation during training (learning curve, best-checkpoint selection): ``10**6 + i``;
* free for the final ``evaluate`` stage: ``[0, 10**6)`` and ``[2 * 10**6, 10**7)``, so the reported
  numbers are not measured on the goals the best checkpoint was selected on.

The env must be deterministic given ``reset(seed=)`` and the actions taken (gymnasium's contract when
all randomness comes from ``self.np_random`` or RNGs seeded from the reset seed).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import gymnasium as gym
import numpy as np

from dpwa_cli.errors import DpwaError

EVAL_SEED_BASE = 1_000_000
TRAIN_SEED_BASE = 10_000_000
_TRAIN_SEED_SPAN = 2**31 - TRAIN_SEED_BASE
_TRAIN_KEY = 0x7472  # spawn key of the training-goal stream
_EXPERT_KEY = 0x7275  # spawn key of the rule-expert episodes' goal stream

EnvFn = Callable[[int], gym.Env]  # env instance seed -> env
PolicyFn = Callable[[np.ndarray], int]  # 392-bit observation -> action id
RewardFn = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (B,392) uint8, (B,) int64 -> (B,)
# RewardFn examples: RewardModel.log_d (learned reward r = r_Human + log D(s, a))

#: keys of the env's final ``info`` that the evaluation averages (missing everywhere -> None)
INFO_KEYS = (
    "success",
    "complete",
    "turns",
    "system_actions",
    "inform_precision",
    "inform_recall",
    "inform_f1",
    "book_rate",
    "malformed",
    "reward_monitor",  # mean D(s, a) of the episode (reward.wrappers.RewardMonitor)
)


def space_dims(env: gym.Env) -> tuple[int, int]:
    """(state bits, number of actions) of an env with MultiBinary(n) / Discrete(k) spaces."""
    obs, act = env.observation_space, env.action_space
    if not (isinstance(obs, gym.spaces.MultiBinary) and len(obs.shape) == 1
            and isinstance(act, gym.spaces.Discrete)):
        raise DpwaError(f"env {env}: expected MultiBinary(n) observations and Discrete(k) actions, "
                        f"got {obs} and {act}")
    return int(obs.shape[0]), int(act.n)


def eval_goal_seeds(n: int) -> list[int]:
    """The fixed goals of the during-training evaluation."""
    return [EVAL_SEED_BASE + i for i in range(n)]


def train_goal_seed(run_seed: int, episode: int) -> int:
    """Reset seed of training episode ``episode`` (0-based) of run ``run_seed``."""
    seq = np.random.SeedSequence(run_seed, spawn_key=(_TRAIN_KEY, episode))
    return TRAIN_SEED_BASE + int(seq.generate_state(1, np.uint64)[0] % _TRAIN_SEED_SPAN)


def expert_goal_seed(run_seed: int, episode: int) -> int:
    """Reset seed of expert episode ``episode`` (0-based) of run ``run_seed`` (a training goal)."""
    seq = np.random.SeedSequence(run_seed, spawn_key=(_EXPERT_KEY, episode))
    return TRAIN_SEED_BASE + int(seq.generate_state(1, np.uint64)[0] % _TRAIN_SEED_SPAN)


class EpisodeStream:
    """The training env's sequence of episodes; resumable mid-episode by replaying its actions."""

    def __init__(self, env: gym.Env, run_seed: int):
        self.env = env
        self.run_seed = run_seed
        self.episode = 0  # episodes started
        self.actions: list[int] = []  # actions taken so far in the current episode
        self.obs: np.ndarray = np.zeros(0, np.uint8)

    def reset(self) -> np.ndarray:
        """Start the next training episode; returns (and keeps) its first observation."""
        obs, _ = self.env.reset(seed=train_goal_seed(self.run_seed, self.episode))
        self.obs = np.array(obs, dtype=np.uint8)  # a copy: envs may reuse their obs buffer
        self.episode += 1
        self.actions = []
        return self.obs

    def step(self, action: int) -> tuple[np.ndarray, float, bool, dict]:
        """(next obs, reward, done, info); ``done`` = terminated or truncated (the turn cap ends
        the dialogue with the failure reward, so it is treated as terminal, as in the reference)."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.obs = np.array(obs, dtype=np.uint8)
        self.actions.append(int(action))
        return self.obs, float(reward), bool(terminated or truncated), info

    def state_dict(self) -> dict:
        return {"episode": self.episode, "actions": list(self.actions)}

    def load_state_dict(self, d: dict) -> None:
        """Re-create the env's mid-episode state: reset to the same goal and replay the actions."""
        self.episode = int(d["episode"]) - 1
        self.reset()
        for a in d["actions"]:
            _, _, done, _ = self.step(a)
            if done:
                raise DpwaError("resume: the env ended an episode early while replaying it "
                                "(env is not deterministic given reset(seed=) and actions)")


def run_episodes(policy_fn: PolicyFn, env: gym.Env, goal_seeds: Sequence[int]) -> dict:
    """Play one episode per goal seed; mean return, length and :data:`INFO_KEYS` of final infos."""
    returns, lengths = [], []
    values: dict[str, list[float]] = {k: [] for k in INFO_KEYS}
    for seed in goal_seeds:
        obs, info = env.reset(seed=int(seed))
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy_fn(obs))
            total += float(reward)
            steps += 1
            done = terminated or truncated
        returns.append(total)
        lengths.append(steps)
        for k in INFO_KEYS:
            if info.get(k) is not None:
                values[k].append(float(info[k]))
    out: dict = {"episodes": len(returns), "return": _mean(returns), "length": _mean(lengths)}
    out.update({k: _mean(v) for k, v in values.items()})
    return out


def evaluate_policy(policy_fn: PolicyFn, env_fn: EnvFn, goal_seeds: Sequence[int]) -> dict:
    """Evaluate ``policy_fn`` on a fresh env (instance seed 0), one episode per goal seed."""
    return run_episodes(policy_fn, env_fn(0), goal_seeds)


class RunningMeans:
    """Means of training statistics between two evaluations (None where nothing was added)."""

    def __init__(self, keys: Sequence[str]):
        self.keys = tuple(keys)
        self.reset()

    def reset(self) -> None:
        self.sums = dict.fromkeys(self.keys, 0.0)
        self.counts = dict.fromkeys(self.keys, 0)

    def add(self, key: str, total: float, count: int = 1) -> None:
        self.sums[key] += float(total)
        self.counts[key] += count

    def means(self) -> dict[str, float | None]:
        return {k: self.sums[k] / self.counts[k] if self.counts[k] else None for k in self.keys}


def _mean(xs: Sequence[float]) -> float | None:
    return float(np.mean(xs)) if len(xs) else None
