"""Recording every dialogue of an evaluation, with its verdict and causes, without changing it.

:class:`DialogueRecorder` wraps an evaluation env (the session's env, or a wrapper of it such as
the reward monitor) and passes every reset and step through unchanged, so the evaluation's
numbers are the ones it computes without it; at each dialogue's end it diagnoses the session
(:mod:`dpwa_cli.failures.causes`). :func:`play_recorded` does the same for a policy that steps a
session directly (the rule and random baselines).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from dpwa_cli.failures.causes import Diagnosis, Dialogue, diagnose
from dpwa_cli.sim.session import DialogueSession, EpisodeMetrics


@dataclass(frozen=True)
class Played:
    """One finished dialogue: its episode seed, goal domains, metrics and diagnosis."""

    episode_seed: int
    domains: tuple[str, ...]
    metrics: EpisodeMetrics
    diagnosis: Diagnosis


def _finish(session: DialogueSession, user_acts: list, system_acts: list) -> Played:
    m = session.metrics()
    dialogue = Dialogue(session.goal, tuple(user_acts), tuple(system_acts), m.capped, m.complete)
    return Played(int(session.seed), tuple(session.goal.domains), m,
                  diagnose(dialogue, session.evaluator))


class DialogueRecorder(gym.Wrapper):
    """Passes an env through unchanged; :attr:`played` gets one :class:`Played` per finished
    dialogue (the env's innermost env must be a ``MultiWozEnv``: its ``session``)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.played: list[Played] = []
        self._user: list = []
        self._system: list = []

    @property
    def session(self) -> DialogueSession:
        return self.env.unwrapped.session

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        out = self.env.reset(seed=seed, options=options)
        self._user = [self.session.last_user_act]
        self._system = []
        return out

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        session = self.session
        self._system.append(session.last_system_act)
        self._user.append(session.last_user_act)
        if terminated or truncated:
            self.played.append(_finish(session, self._user, self._system))
        return obs, reward, terminated, truncated, info


def play_recorded(session: DialogueSession, seed: int,
                  policy: Callable[[DialogueSession], tuple]) -> Played:
    """:func:`~dpwa_cli.sim.session.run_episode` of ``policy`` on episode ``seed``, recorded."""
    session.reset(seed)
    user, system = [session.last_user_act], []
    done = False
    while not done:
        _, done = policy(session)
        system.append(session.last_system_act)
        user.append(session.last_user_act)
    return _finish(session, user, system)
