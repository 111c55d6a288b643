"""The expert memory of the paper code's WDQN: episodes an expert policy plays in the training
world, with that world's user and rewards (docs/paper-code.md §6.4; the paper's text uses the
training set's human turns instead, :class:`~dpwa_cli.agents.buffers.HumanData`).

An expert is made for one env by an :data:`ExpertFn` and answers ``reset()`` at each dialogue's
start and ``act() -> action index`` at each turn; :class:`RuleExpert` is the hand-written rule
policy of :mod:`dpwa_cli.sim.rule_policy` acting on the env's tracked state, its act projected
onto the action vocabulary (so the env decodes what the rule policy meant).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import gymnasium as gym
import numpy as np

from dpwa_cli.agents.buffers import ReplayBuffer
from dpwa_cli.agents.evaluation import RewardFn, expert_goal_seed, space_dims
from dpwa_cli.errors import DpwaError


class Expert(Protocol):
    def reset(self) -> None: ...

    def act(self) -> int: ...


ExpertFn = Callable[[gym.Env], Expert]


class RuleExpert:
    """The rule policy in a :class:`~dpwa_cli.sim.env.MultiWozEnv` (or a wrapper of one): it
    reads the session's tracked state and says the vocabulary entry its act maps onto."""

    def __init__(self, env: gym.Env):
        from dpwa_cli.sim.env import MultiWozEnv
        from dpwa_cli.sim.rule_policy import RulePolicy

        base = env.unwrapped
        if not isinstance(base, MultiWozEnv):
            raise DpwaError(f"dqn expert_source='rule': the rule policy plays MultiWOZ envs, "
                            f"got {type(base).__name__}")
        self.session, self.vocab = base.session, base.resources.vocab
        self.policy = RulePolicy(self.session.db, vocab=self.vocab)
        self.reqmore = self.vocab.map_act({"general-reqmore": [["none", "none"]]})[0]

    def reset(self) -> None:
        self.policy.reset()

    def act(self) -> int:
        act = self.policy.act(self.session.state)
        return self.vocab.map_act(act)[0] if act else self.reqmore


def rule_expert(env: gym.Env) -> Expert:
    """The default :data:`ExpertFn`: the rule policy."""
    return RuleExpert(env)


def rule_memory(env: gym.Env, expert: Expert, run_seed: int, episodes: int,
                reward_fn: RewardFn | None = None) -> ReplayBuffer:
    """``episodes`` dialogues of ``expert`` in ``env`` on goals of their own
    (:func:`~dpwa_cli.agents.evaluation.expert_goal_seed`), every transition with the env's
    reward plus ``reward_fn`` (a learned reward's log D, as for the agent's own transitions),
    as a full replay buffer."""
    states, actions, rewards, next_states, dones = [], [], [], [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=expert_goal_seed(run_seed, k))
        expert.reset()
        done = False
        while not done:
            action = int(expert.act())
            nxt, reward, terminated, truncated, _ = env.step(action)
            done = bool(terminated or truncated)
            states.append(np.array(obs, np.uint8))
            actions.append(action)
            rewards.append(float(reward))
            next_states.append(np.array(nxt, np.uint8))
            dones.append(done)
            obs = nxt
    state_dim, _ = space_dims(env)
    memory = ReplayBuffer(len(states), state_dim)
    r = np.asarray(rewards, np.float32)
    s, a = np.stack(states), np.asarray(actions, np.int64)
    if reward_fn is not None:
        r += np.asarray(reward_fn(s, a), np.float32)
    memory.fill(s, a, r, np.stack(next_states), np.asarray(dones, np.float32))
    return memory
