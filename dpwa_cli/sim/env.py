"""The MultiWOZ dialogue environment, ``gymnasium.make("dpwa/MultiWOZ-v0")`` (docs/design.md §3).

Observation: the 392-bit state after the user's last act, a uint8 array in a
:class:`StateSpace` (a ``MultiBinary(392)`` declaring dtype uint8, so checkers such as SB3's
``check_env`` find observations of the space's dtype). Action:
an index into the action vocabulary (``Discrete(len(vocab))``, 300 by default), decoded into a
concrete system act by :class:`~dpwa_cli.multiwoz.actions.ActionDecoder`.

Reward r_Human (docs/paper-code.md §5.3): -1 per system action; on the last one instead +2T on success or
-T on failure (T = ``max_turn`` = 40), success being the strict evaluator's (``success``) or the
agenda user's (``complete``), by ``success_criterion``. Learned rewards are wrappers around this
env (they see the observation and the action).

Episode end: ``terminated`` when the user ends the dialogue. The turn cap (``max_turn // 2`` = 20
system actions; the agenda user says bye without reacting) is part of the task, as in the
reference, where it pays the final reward and the agents treat it as done: by default it is
``terminated`` too, with ``info["capped"] = True``. ``cap_truncates=True`` reports it as
``truncated`` instead, for agents that want to bootstrap through the cap.

Seeding: ``reset(seed=s)`` seeds ``self.np_random`` and plays episode ``s`` (the same dialogue as
``DialogueSession.reset(s)``; with a fixed goal list, goal ``s % len(goals)``); a reset without a
seed plays the episode seed drawn from ``self.np_random``. ``options={"episode_seed": k}``
plays episode ``k`` without reseeding. An env never seeded starts as if seeded with 0 (no OS
entropy: runs are reproducible by default). ``info`` at reset has ``episode_seed``; at the end of an
episode the :class:`~dpwa_cli.sim.session.EpisodeMetrics` fields and ``is_success`` (the outcome the
final reward paid for, by ``success_criterion``; the key SB3 and other toolkits log).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from dpwa_cli.data.convlab import load_split
from dpwa_cli.errors import DpwaError
from dpwa_cli.layout import Layout, find_project
from dpwa_cli.multiwoz.actions import ActionDecoder, ActionVocab, load_vocab
from dpwa_cli.multiwoz.db import Database
from dpwa_cli.multiwoz.dst import ValueNormalizer
from dpwa_cli.multiwoz.evaluator import HumanReward
from dpwa_cli.multiwoz.goals import GoalModel, goals_from_split, load_goal_model
from dpwa_cli.multiwoz.state import STATE_DIM
from dpwa_cli.sim import ENV_ID, register_env  # noqa: F401  (ENV_ID re-exported)
from dpwa_cli.sim.session import (
    SUCCESS_CRITERIA,
    DialogueSession,
    GoalSource,
    SessionConfig,
    format_dialogue,
)
from dpwa_cli.sim.worlds import World, get_world, goal_model_name

SEED_BOUND = 2**63 - 1  # episode seeds drawn by an env are below this
register_env()  # gym.make(ENV_ID) works once this module is imported


@dataclass(frozen=True)
class SimResources:
    """Everything a simulated dialogue reads, built once and shared by many sessions."""

    db: Database
    vocab: ActionVocab
    decoder: ActionDecoder
    normalizer: ValueNormalizer
    goals: GoalSource
    world: World | None = None  # None: dpwa's own rules (see dpwa_cli.sim.worlds)

    def __deepcopy__(self, memo: dict) -> SimResources:
        # Read-only and shared by design (gymnasium deep-copies make() kwargs); the DB's
        # mappingproxy records could not be copied anyway.
        return self

    @classmethod
    def build(cls, db: Database, vocab: ActionVocab, goals: GoalSource,
              decoder: ActionDecoder | None = None,
              normalizer: ValueNormalizer | None = None,
              world: World | str | None = None) -> SimResources:
        """From in-memory objects (the decoder and normaliser are built when omitted). With a
        ``world`` (a World or its name), the DB is that world's route rule."""
        if isinstance(world, str):
            world = get_world(world)
        if world is not None and db.honour_routes != world.honour_routes:
            db = db.with_routes(world.honour_routes)
            decoder = None
        if not isinstance(goals, GoalModel):
            goals = tuple(goals)
            if not goals:
                raise DpwaError("goals: expected a goal model or at least one goal")
        return cls(db, vocab, decoder or ActionDecoder(vocab, db),
                   normalizer or ValueNormalizer.from_database(db), goals, world)

    @classmethod
    def load(cls, db_dir: str | Path | None = None, vocab_path: str | Path | None = None,
             goal_model_path: str | Path | None = None,
             goal_split: str | Path | None = None,
             world: World | str | None = None, *,
             project: str | Path | None = None) -> SimResources:
        """From the pipeline artifacts: explicit paths, or those of the dpwa project rooted at
        ``project`` (its DB, vocabulary and the world's goal model, see
        :func:`~dpwa_cli.sim.worlds.goal_model_name`) for the ones not given. Without ``project``
        and with a path missing, the project is the one holding the working directory (as
        ``agents.load`` finds its project), so ``gym.make(ENV_ID)`` works inside a project.
        ``goal_split`` (a ConvLab split file) replaces the goal model by that split's verbatim
        goals (sorted dialogue ids); ``world`` as in :meth:`build`."""
        if isinstance(world, str):
            world = get_world(world)
        complete = db_dir is not None and vocab_path is not None and (
            goal_model_path is not None or goal_split is not None)
        if project is None and not complete:
            project = find_project(Path.cwd())
            if project is None:
                raise DpwaError(
                    f"env: {Path.cwd()} is not inside a dpwa project (no dvc.yaml here or in a "
                    "parent); run there, or pass project= (a dpwa project directory) or "
                    "db_dir=, vocab_path= and goal_model_path= (or goal_split=)")
        if project is not None:
            layout = Layout(project)
            db_dir = layout.db_dir if db_dir is None else db_dir
            vocab_path = layout.vocab if vocab_path is None else vocab_path
            if goal_model_path is None and goal_split is None:
                goal_model_path = layout.goal_model(goal_model_name(world))
        db = Database.load(Path(db_dir),
                           honour_routes=world.honour_routes if world is not None else True)
        vocab = load_vocab(Path(vocab_path))
        if goal_split is not None:
            goals: GoalSource = goals_from_split(load_split(Path(goal_split)))
        else:
            goals = load_goal_model(goal_model_path)
        return cls.build(db, vocab, goals, world=world)

    def session(self, config: SessionConfig | None = None,
                obs: np.ndarray | None = None) -> DialogueSession:
        """A new session over these resources (``obs``: the buffer it encodes into); it plays in
        the resources' world unless ``config`` names one."""
        if self.world is not None:
            config = config or SessionConfig()
            if config.world is None:
                config = replace(config, world=self.world)
        return DialogueSession(self.db, self.vocab, self.decoder, self.goals, config,
                               normalizer=self.normalizer, obs=obs)


class StateSpace(spaces.MultiBinary):
    """``MultiBinary(n)`` with uint8 elements: the dtype the simulator, tables and learners use
    (gymnasium's MultiBinary says int8), declared so the space and the observations agree."""

    def __init__(self, n: int | tuple[int, ...], seed: int | np.random.Generator | None = None) -> None:
        super().__init__(n, seed)
        self.dtype = np.dtype(np.uint8)


def check_criterion(success_criterion: str) -> str:
    if success_criterion not in SUCCESS_CRITERIA:
        raise DpwaError(f"success_criterion: expected one of {', '.join(SUCCESS_CRITERIA)}, "
                        f"got {success_criterion!r}")
    return success_criterion


class MultiWozEnv(gym.Env[np.ndarray, int]):
    """One simulated dialogue per episode; see the module docstring for the contract.

    Build from a dpwa project (``project=``, else the one holding the working directory: its
    artifacts, see :meth:`SimResources.load`), from
    artifact paths (``db_dir``, ``vocab_path``, ``goal_model_path`` or ``goal_split``) or from
    memory: ``resources=SimResources.build(db, vocab, goals)``, which wins when given.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        db_dir: str | Path | None = None,
        vocab_path: str | Path | None = None,
        goal_model_path: str | Path | None = None,
        goal_split: str | Path | None = None,
        success_criterion: str = "success",
        max_turn: int = 40,
        cap_truncates: bool = False,
        record: bool = False,
        render_mode: str | None = None,
        resources: SimResources | None = None,
        world: str | None = None,
        project: str | Path | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise DpwaError(f"render_mode: expected None or 'ansi', got {render_mode!r}")
        if resources is None:
            resources = SimResources.load(db_dir, vocab_path, goal_model_path, goal_split,
                                          world=world, project=project)
        elif world is not None:
            resources = SimResources.build(resources.db, resources.vocab, resources.goals,
                                           normalizer=resources.normalizer, world=world)
        self.resources = resources
        self.success_criterion = check_criterion(success_criterion)
        self.max_turn = int(max_turn)
        self.cap_truncates = bool(cap_truncates)
        self.render_mode = render_mode
        self.reward_fn = HumanReward(max_turn=self.max_turn)
        self.session = resources.session(SessionConfig(max_turn=self.max_turn, record=record))
        self.observation_space = StateSpace(STATE_DIM)
        self.action_space = spaces.Discrete(len(resources.vocab))
        self._n_actions = len(resources.vocab)

    @property
    def last_system_act(self) -> dict:
        """The concrete system act of the last step (debugging)."""
        return self.session.last_system_act

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is None and self._np_random is None:
            # Never seeded: start from seed 0 rather than OS entropy (reproducible by default).
            self._np_random, self._np_random_seed = seeding.np_random(0)
        if options and "episode_seed" in options:
            episode = int(options["episode_seed"])
        elif seed is not None:
            episode = int(seed)
        else:
            episode = int(self.np_random.integers(0, SEED_BOUND))
        self.session.reset(episode)
        return self.session.obs.copy(), {"episode_seed": episode}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = int(action)
        if not 0 <= a < self._n_actions:
            raise DpwaError(f"action: expected an index in [0, {self._n_actions}), got {action!r}")
        session = self.session
        _, done = session.step_index(a)
        if not done:
            return session.obs.copy(), self.reward_fn.step(), False, False, {}
        m = session.metrics()
        won = m.success if self.success_criterion == "success" else m.complete
        truncated = m.capped and self.cap_truncates
        info = m.as_dict()
        info["episode_seed"] = session.seed
        info["is_success"] = bool(won)
        return session.obs.copy(), float(self.reward_fn.final(won)), not truncated, truncated, info

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        s = self.session
        if s.config.record and s.log:
            return "\n".join(format_dialogue(s.log))
        return "\n".join(format_dialogue([
            {"speaker": "system", "act": s.last_system_act},
            {"speaker": "user", "act": s.last_user_act},
        ]))
