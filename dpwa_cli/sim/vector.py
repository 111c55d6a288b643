"""Many dialogues stepped together: one (N, 392) observation array, per-episode seeds.

:class:`BatchedSessions` is the core: N :class:`DialogueSession` objects that encode straight
into the rows of one array, restarted from a stream of episode seeds as they finish. Each
episode is exactly ``DialogueSession.reset(seed)`` followed by the same actions, so a batched run
gives the same transitions and metrics per seed as stepping the sessions one by one (sessions
share only read-only tables and memo caches).

:class:`VectorMultiWozEnv` wraps it as a ``gymnasium.vector.VectorEnv`` with same-step autoreset:
a finished row of the returned observations already holds the next episode's first state; the
terminal state is in ``infos["final_obs"]`` and the episode metrics in ``infos["final_info"]``
(each key with its ``_key`` mask, as in Gymnasium; metrics that are None for an episode, such
as the book rate of a goal without bookings, are NaN there), and the next episode's seed in
``infos["episode_seed"]``. ``gymnasium.make_vec("dpwa/MultiWOZ-v0", n)`` builds it through
:func:`make_vector_env`, seeded row by row as N :class:`~dpwa_cli.sim.env.MultiWozEnv` in a
``SyncVectorEnv`` with same-step autoreset would be (docs/design.md §2).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.evaluator import HumanReward
from dpwa_cli.multiwoz.state import STATE_DIM
from dpwa_cli.sim.env import SEED_BOUND, SimResources, StateSpace, check_criterion
from dpwa_cli.sim.session import DialogueSession, EpisodeMetrics, SessionConfig, derive_seed


@dataclass(frozen=True)
class Finished:
    """One episode that ended in a batched step."""

    slot: int
    seed: int
    metrics: EpisodeMetrics


class BatchedSessions:
    """N dialogue sessions writing their states into ``self.obs`` (N, 392) uint8.

    ``start(seeds)`` takes episode seeds from an iterable (finite or not) in order, one per
    (re)started episode. When a finite stream runs out, finished slots go idle
    (``active[i]`` False); their actions are ignored. ``start_rows(seed_of)`` instead asks
    ``seed_of(slot)`` for each slot's next episode (each row its own stream).
    """

    def __init__(self, n: int, resources: SimResources, config: SessionConfig | None = None):
        if n < 1:
            raise DpwaError(f"num_envs: expected >= 1, got {n}")
        self.n = n
        self.resources = resources
        self.obs = np.zeros((n, STATE_DIM), dtype=np.uint8)
        self.sessions: list[DialogueSession] = [
            resources.session(config, obs=self.obs[i]) for i in range(n)
        ]
        self.active = np.zeros(n, dtype=bool)
        self.done = np.zeros(n, dtype=bool)
        self.final_obs = np.zeros((n, STATE_DIM), dtype=np.uint8)
        self._seeds: Iterator[int] = iter(())
        self._seed_of: Callable[[int], int | None] | None = None
        self._entry_ok = self.sessions[0]._entry_ok
        self._n_actions = len(resources.vocab)

    def start(self, seeds: Iterable[int]) -> np.ndarray:
        """(Re)start every slot from ``seeds``; returns ``self.obs``."""
        self._seeds = iter(seeds)
        self._seed_of = None
        return self._start_all()

    def start_rows(self, seed_of: Callable[[int], int | None]) -> np.ndarray:
        """(Re)start every slot with ``seed_of(slot)`` and restart each finished slot the same
        way (None: the slot goes idle); returns ``self.obs``."""
        self._seed_of = seed_of
        return self._start_all()

    def _start_all(self) -> np.ndarray:
        self.done[:] = False
        for i in range(self.n):
            self._restart(i)
        return self.obs

    def _restart(self, i: int) -> bool:
        seed = self._seed_of(i) if self._seed_of is not None else next(self._seeds, None)
        if seed is None:
            self.active[i] = False
            self.obs[i] = 0
            return False
        self.sessions[i].reset(int(seed))
        self.active[i] = True
        return True

    @property
    def running(self) -> bool:
        """Whether any slot still has an episode."""
        return bool(self.active.any())

    def step(self, actions: Sequence[int] | np.ndarray) -> list[Finished]:
        """Step every active slot with its vocabulary index; restart the finished ones.

        After the call ``self.done[i]`` says slot i's episode ended in this step (its terminal
        state is in ``self.final_obs[i]``) and ``self.obs[i]`` is the next episode's start.
        """
        if len(actions) != self.n:
            raise DpwaError(f"actions: expected {self.n} indices, got {len(actions)}")
        acts = actions.tolist() if isinstance(actions, np.ndarray) else list(actions)
        return self._step([(s.step_index, a) for s, a in zip(self.sessions, acts, strict=True)],
                          acts)

    def step_acts(self, acts: Sequence[dict | None]) -> list[Finished]:
        """:meth:`step` with concrete system acts (e.g. a rule policy); idle slots take None."""
        if len(acts) != self.n:
            raise DpwaError(f"acts: expected {self.n} acts, got {len(acts)}")
        return self._step([(s.step_act, a) for s, a in zip(self.sessions, acts, strict=True)],
                          None)

    def _step(self, calls: list, indices: list | None) -> list[Finished]:
        finished: list[Finished] = []
        done = self.done
        active = self.active
        n_actions = self._n_actions
        for i, (fn, a) in enumerate(calls):
            if not active[i]:
                done[i] = False
                continue
            if indices is not None and not 0 <= a < n_actions:
                raise DpwaError(f"actions[{i}]: expected an index in [0, {n_actions}), got {a!r}")
            _, d = fn(a)
            done[i] = d
            if d:
                session = self.sessions[i]
                finished.append(Finished(i, session.seed, session.metrics()))
                self.final_obs[i] = self.obs[i]
                self._restart(i)
        return finished


class VectorMultiWozEnv(VectorEnv):
    """``num_envs`` MultiWOZ dialogues as a Gymnasium vector env (same-step autoreset).

    Episode seeds, ``seeding="stream"`` (the default): ``reset(seed=s)`` draws them from
    ``episode_seeds(s, ...)`` (continued without end), whichever row finishes first taking the
    next; ``reset(options={"seeds": [...]})`` uses the given seeds first and continues with that
    stream. ``seeding="envs"``: row i is a :class:`~dpwa_cli.sim.env.MultiWozEnv` of its own, as
    in Gymnasium's ``SyncVectorEnv``: ``reset(seed=s)`` seeds it with ``s + i`` (a list: one seed
    per row) and plays that episode, and each autoreset plays the episode seed drawn from that
    row's generator, so N rows step exactly as N single envs. Rewards, success criterion, the cap and where the resources come
    from (``resources``, ``project`` or artifact paths) follow :class:`~dpwa_cli.sim.env.MultiWozEnv`.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        db_dir: str | Path | None = None,
        vocab_path: str | Path | None = None,
        goal_model_path: str | Path | None = None,
        goal_split: str | Path | None = None,
        success_criterion: str = "success",
        max_turn: int = 40,
        cap_truncates: bool = False,
        resources: SimResources | None = None,
        copy: bool = True,
        project: str | Path | None = None,
        world: str | None = None,
        seeding: str = "stream",
    ) -> None:
        if seeding not in SEEDINGS:
            raise DpwaError(f"seeding: expected one of {', '.join(SEEDINGS)}, got {seeding!r}")
        if resources is None:
            resources = SimResources.load(db_dir, vocab_path, goal_model_path, goal_split,
                                          world=world, project=project)
        elif world is not None:
            resources = SimResources.build(resources.db, resources.vocab, resources.goals,
                                           normalizer=resources.normalizer, world=world)
        self.resources = resources
        self.seeding = seeding
        self._row_random: list[np.random.Generator | None] = [None] * num_envs
        self.num_envs = num_envs
        self.success_criterion = check_criterion(success_criterion)
        self.cap_truncates = bool(cap_truncates)
        self.copy = copy
        self.batch = BatchedSessions(num_envs, resources, SessionConfig(max_turn=max_turn))
        reward = HumanReward(max_turn=max_turn)
        self._step_reward = float(reward.step())
        self._win, self._lose = float(reward.final(True)), float(reward.final(False))
        self.single_observation_space = StateSpace(STATE_DIM)
        self.single_action_space = spaces.Discrete(len(resources.vocab))
        self.observation_space = StateSpace((num_envs, STATE_DIM))
        self.action_space = spaces.MultiDiscrete(np.full(num_envs, len(resources.vocab)))
        self._rewards = np.zeros(num_envs, dtype=np.float64)
        self._terminated = np.zeros(num_envs, dtype=bool)
        self._truncated = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        if self.seeding == "envs":
            return self._reset_rows(seed)
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
            base = seed
        else:
            if self._np_random is None:  # never seeded: as if seeded with 0 (reproducible)
                self._np_random, self._np_random_seed = seeding.np_random(0)
            base = int(self._np_random.integers(0, 2**62))
        first = list((options or {}).get("seeds", ()))
        self.batch.start(_chain(first, _endless(base)))
        seeds = np.array([s.seed for s in self.batch.sessions], dtype=np.int64)
        obs = self.batch.obs
        return (obs.copy() if self.copy else obs), {"episode_seed": seeds}

    def _reset_rows(self, seed: int | Sequence[int | None] | None) -> tuple[np.ndarray, dict]:
        """``seeding="envs"``: each row resets as ``MultiWozEnv.reset(seed=...)`` would."""
        if seed is None or isinstance(seed, int | np.integer):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise DpwaError(f"seed: expected {self.num_envs} seeds (one per row), got "
                                f"{len(seeds)}")
        first = iter(seeds)

        def seed_of(i: int) -> int:
            row_seed = next(first, None)
            if row_seed is not None:
                self._row_random[i], _ = seeding.np_random(int(row_seed))
                return int(row_seed)
            if self._row_random[i] is None:  # never seeded: as if seeded with 0, as MultiWozEnv
                self._row_random[i], _ = seeding.np_random(0)
            return int(self._row_random[i].integers(0, SEED_BOUND))

        self.batch.start_rows(seed_of)
        obs = self.batch.obs
        return (obs.copy() if self.copy else obs), {
            "episode_seed": np.array([s.seed for s in self.batch.sessions], dtype=np.int64),
            "_episode_seed": np.ones(self.num_envs, dtype=bool)}

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        batch = self.batch
        finished = batch.step(np.asarray(actions).reshape(self.num_envs))
        rewards, term, trunc = self._rewards, self._terminated, self._truncated
        rewards.fill(self._step_reward)
        term.fill(False)
        trunc.fill(False)
        infos: dict[str, Any] = {}
        for f in finished:
            m = f.metrics
            won = m.success if self.success_criterion == "success" else m.complete
            rewards[f.slot] = self._win if won else self._lose
            if m.capped and self.cap_truncates:
                trunc[f.slot] = True
            else:
                term[f.slot] = True
            info = {k: (_NAN if v is None else v) for k, v in m.as_dict().items()}
            info["episode_seed"] = f.seed
            info["is_success"] = bool(won)
            infos = self._add_info(
                infos, {"final_obs": batch.final_obs[f.slot].copy(), "final_info": info}, f.slot)
            if batch.active[f.slot]:  # the restarted row's episode, as a reset's info says
                infos = self._add_info(
                    infos, {"episode_seed": int(batch.sessions[f.slot].seed)}, f.slot)
        obs = batch.obs
        return ((obs.copy() if self.copy else obs), rewards.copy(), term.copy(), trunc.copy(),
                infos)


_NAN = float("nan")
SEEDINGS = ("stream", "envs")


def make_vector_env(num_envs: int, **kwargs: Any) -> VectorMultiWozEnv:
    """The ``vector_entry_point`` of ``dpwa/MultiWOZ-v0``: ``gymnasium.make_vec(ENV_ID, n,
    ...)`` gets a :class:`VectorMultiWozEnv` whose rows are seeded as n single envs
    (``seeding="envs"``), so it steps exactly as Gymnasium's ``SyncVectorEnv`` of them with
    same-step autoreset would; the other keywords are :class:`VectorMultiWozEnv`'s."""
    kwargs.setdefault("seeding", "envs")
    return VectorMultiWozEnv(num_envs, **kwargs)


def _endless(seed: int) -> Iterator[int]:
    """The endless form of ``episode_seeds(seed, n)`` (same first n seeds)."""
    i = 0
    while True:
        yield derive_seed(seed, f"episode/{i}")
        i += 1


def _chain(first: list[int], rest: Iterator[int]) -> Iterator[int]:
    yield from first
    yield from rest
