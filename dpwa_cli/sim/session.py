"""One simulated dialogue: a system policy against the agenda user (docs/paper-code.md §3-5, docs/design.md §3).

A :class:`DialogueSession` owns one user, one tracker state and one evaluator and runs them in the
order the reference does. Per system action::

    system act -> DST.update_system -> evaluator.add_system_act -> user.respond
               -> evaluator.add_user_act -> DST.update_user -> 392-bit encoding

The state the policy sees at system turn t is the state after the user's act t (the opening act
for t = 0). A dialogue ends when the user ends it (goal complete, gave up, or the turn cap: the
agenda user says bye without reacting once its counter, 2 per user turn, exceeds ``max_turn``,
so at most ``max_turn // 2`` system actions; the session enforces the same cap itself).

Seeding: ``reset(seed)`` fixes everything. The goal comes from ``sample_goal(model, db,
derive_seed(seed, "goal"))`` or, for a fixed list of goals, ``goals[seed % len(goals)]``; the
user's randomness is ``random.Random(derive_seed(seed, "user"))``. Nothing else is random.

A malformed system act (not a dict; an unknown ``Domain-Intent`` key; a slot outside the domain's
DA abbreviations; a pair that is not two strings) is replaced by the empty act for every
component and counted in :attr:`EpisodeMetrics.malformed`; it never raises.
"""

from __future__ import annotations

import hashlib
import random
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from dpwa_cli.errors import DpwaError, shown
from dpwa_cli.multiwoz.actions import ActionDecoder, ActionVocab, split_atom
from dpwa_cli.multiwoz.db import Database
from dpwa_cli.multiwoz.dst import DialogueState, RuleDST, ValueNormalizer, copy_state
from dpwa_cli.multiwoz.evaluator import Evaluator
from dpwa_cli.multiwoz.goals import Goal, GoalModel, sample_goal
from dpwa_cli.multiwoz.ontology import GENERAL_INTENTS, SYS_DA, SYS_INTENTS
from dpwa_cli.multiwoz.state import STATE_DIM, active_indices
from dpwa_cli.sim.user import AgendaConfig, AgendaUser
from dpwa_cli.sim.worlds import DPWA, World, goal_rules

SUCCESS_CRITERIA: tuple[str, ...] = ("success", "complete")


def derive_seed(seed: int, purpose: str) -> int:
    """A 63-bit seed for one ``purpose`` ("goal", "user", "policy", ...) of episode ``seed``.

    Hash-derived, so the goal and the user's choices are independent streams of one seed.
    """
    digest = hashlib.blake2b(f"{int(seed)}/{purpose}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big") >> 1


def episode_seeds(seed: int, n: int) -> list[int]:
    """``n`` distinct-looking episode seeds for a run seeded by ``seed`` (deterministic)."""
    return list(iter_episode_seeds(seed, n))


def iter_episode_seeds(seed: int, n: int) -> Iterator[int]:
    """:func:`episode_seeds` one at a time, so a run of any length holds one seed at once."""
    return (derive_seed(seed, f"episode/{i}") for i in range(n))


@dataclass(frozen=True)
class SessionConfig:
    """Settings of a simulated dialogue."""

    max_turn: int = 40          # T: user + system turns; the cap is max_turn // 2 system actions
    record: bool = False        # keep the dialogue log (acts per turn, beliefs on system turns)
    agenda: AgendaConfig | None = None  # user settings; None: AgendaConfig(max_turn=max_turn)
    world: World | None = None  # None: dpwa's rules on the DB as given; else that world's

    def agenda_config(self) -> AgendaConfig:
        """The user's settings: ``agenda`` if given, else the world's (or dpwa's) user."""
        if self.agenda is not None:
            return self.agenda
        return (self.world or DPWA).agenda_config(self.max_turn)

    def user(self, db: Database) -> AgendaUser:
        """A fresh user: the one ``agenda``'s switches pick if given, else the world's."""
        if self.agenda is not None:
            return AgendaUser(db, self.agenda)
        return (self.world or DPWA).user(db, self.max_turn)

    @property
    def max_system_actions(self) -> int:
        return self.max_turn // 2


@dataclass(frozen=True)
class EpisodeMetrics:
    """Per-dialogue results (docs/paper-code.md §5; docs/design.md §3 names)."""

    success: bool                   # strict evaluator: all requests informed, bookings right
    complete: bool                  # the agenda user's goal is complete
    inform_precision: float | None  # None: the goal requests nothing
    inform_recall: float | None
    inform_f1: float | None
    book_rate: float | None         # None: the goal books nothing
    turns: int                      # user + system turns (the user's opening and closing act too)
    system_actions: int
    malformed: int                  # malformed system acts (treated as empty)
    capped: bool                    # ended by the turn cap

    def as_dict(self) -> dict:
        return asdict(self)


# --- well-formedness of system acts -----------------------------------------------------------

def _valid_keys() -> dict[str, frozenset[str] | None]:
    """``Domain-Intent`` -> allowed DA slots (``None``: general acts, any pairs)."""
    keys: dict[str, frozenset[str] | None] = {}
    for da, pairs in SYS_DA.items():
        slots = frozenset(a for a, _ in pairs) | {"none"}
        for intent in SYS_INTENTS:
            keys[f"{da}-{intent}"] = slots
    for intent in GENERAL_INTENTS:
        keys[f"general-{intent}"] = None
    return keys


_VALID_KEYS = _valid_keys()
_INVALID = frozenset()  # sentinel distinct from None


def well_formed(act: object) -> bool:
    """Whether ``act`` is a system act every component understands (see the module doc)."""
    if not isinstance(act, dict):
        return False
    valid = _VALID_KEYS
    for key, pairs in act.items():
        slots = valid.get(key, _INVALID) if isinstance(key, str) else _INVALID
        if slots is _INVALID or not isinstance(pairs, (list, tuple)):
            return False
        for pair in pairs:
            if not isinstance(pair, (list, tuple)) or len(pair) != 2:
                return False
            s, v = pair
            if not isinstance(s, str) or not isinstance(v, str):
                return False
            if slots is not None and s not in slots:
                return False
    return True


def entry_well_formed(atoms: Sequence[str]) -> bool:
    """Whether every atom of a vocabulary entry names a known key and slot."""
    for atom in atoms:
        d, i, s = split_atom(atom)
        slots = _VALID_KEYS.get(f"{d}-{i}", _INVALID)
        if slots is _INVALID or (slots is not None and s not in slots):
            return False
    return True


# --- the session ------------------------------------------------------------------------------

GoalSource = GoalModel | Sequence[Goal]


class DialogueSession:
    """One dialogue at a time between a system policy and the agenda user.

    ``goals`` is a :class:`GoalModel` (goals sampled per seed) or a fixed sequence of goals
    (``goals[seed % len(goals)]``). Without ``vocab`` only :meth:`step_act` works (e.g. the
    rule policy). ``normalizer`` lets many sessions share one value normaliser
    (built from ``db`` when omitted). ``obs`` is the buffer the state bits are written to; pass a
    row of a batch array to encode in place (see :mod:`dpwa_cli.sim.vector`).
    """

    def __init__(
        self,
        db: Database,
        vocab: ActionVocab | None,
        decoder: ActionDecoder | None,
        goals: GoalSource,
        config: SessionConfig | None = None,
        *,
        normalizer: ValueNormalizer | None = None,
        obs: np.ndarray | None = None,
    ) -> None:
        self.config = config = config or SessionConfig()
        world = config.world
        if world is not None and db.honour_routes != world.honour_routes:
            db = db.with_routes(world.honour_routes)
            if decoder is not None:
                decoder = ActionDecoder(decoder.vocab, db)
        self.db = db
        self.vocab = vocab
        if decoder is None and vocab is not None:
            decoder = ActionDecoder(vocab, db)
        self.decoder = decoder
        if isinstance(goals, GoalModel):
            self._model: GoalModel | None = goals
            self._goals: tuple[Goal, ...] = ()
        else:
            self._model = None
            self._goals = tuple(goals)
            if not self._goals:
                raise DpwaError("goals: expected a goal model or at least one goal")
        self.dst = RuleDST(normalizer or ValueNormalizer.from_database(db), db)
        self.user = config.user(db)
        self.evaluator = Evaluator(db, (world or DPWA).evaluator)
        # ConvLab-2's final-goal check compares the values the user heard (its own record).
        self.evaluator.reqt_values = getattr(self.user, "reqt_values", None)
        self.obs = obs if obs is not None else np.zeros(STATE_DIM, dtype=np.uint8)
        # Vocabulary entries some component would not understand decode to the empty act.
        self._entry_ok: tuple[bool, ...] = (
            tuple(entry_well_formed(e) for e in vocab.entries) if vocab is not None else ())
        self._cap = self.config.max_system_actions
        self.state: DialogueState = self.dst.init_state()
        self.goal: Goal | None = None
        self.seed: int | None = None
        self.done = True
        self.system_actions = 0
        self.malformed = 0
        self.capped = False
        self.last_system_act: dict = {}
        self.last_user_act: dict = {}
        self.log: list[dict] = []
        self._metrics: EpisodeMetrics | None = None

    # --- API ------------------------------------------------------------------------------

    def goal_for(self, seed: int) -> Goal:
        """The goal of episode ``seed``."""
        if self._model is None:
            return self._goals[seed % len(self._goals)]
        return sample_goal(self._model, self.db, derive_seed(seed, "goal"),
                           goal_rules(self._model, self.db, self.config.world))

    def reset(self, seed: int) -> DialogueState:
        """Start episode ``seed``; return the state after the user's opening act."""
        goal = self.goal_for(seed)
        self.seed = seed
        self.goal = goal
        self.state = state = self.dst.init_state()
        self.evaluator.reset(goal)
        self.done = False
        self.system_actions = 0
        self.malformed = 0
        self.capped = False
        self.last_system_act = {}
        self._metrics = None
        user_act = self.user.reset(goal, random.Random(derive_seed(seed, "user")))
        self.last_user_act = user_act
        self.evaluator.add_user_act(user_act)
        self.dst.update_user(state, user_act)
        if self.config.record:
            self.log = [{"speaker": "user", "act": user_act}]
        self._encode()
        return state

    def step_index(self, index: int) -> tuple[DialogueState, bool]:
        """Decode vocabulary ``index`` in the current state and take it as the system act."""
        if self.decoder is None:
            raise DpwaError("session: step_index needs an action vocabulary")
        if self._entry_ok[index]:
            return self._step(self.decoder.decode(index, self.state), False)
        return self._step({}, True)

    def step_act(self, system_act: dict) -> tuple[DialogueState, bool]:
        """Take a concrete system act (act format); malformed acts count and become ``{}``."""
        if well_formed(system_act):
            return self._step(system_act, False)
        return self._step({}, True)

    def metrics(self) -> EpisodeMetrics:
        """Results of the finished episode (DpwaError while it is still running)."""
        if not self.done or self.goal is None:
            raise DpwaError("session: metrics() needs a finished episode")
        if self._metrics is None:
            ev = self.evaluator
            p, r, f1 = ev.inform_f1()
            self._metrics = EpisodeMetrics(
                success=bool(ev.success()),
                complete=bool(self.user.complete),
                inform_precision=p,
                inform_recall=r,
                inform_f1=f1,
                book_rate=ev.book_rate(),
                turns=2 * self.system_actions + 1,
                system_actions=self.system_actions,
                malformed=self.malformed,
                capped=self.capped,
            )
        return self._metrics

    # --- internals ------------------------------------------------------------------------

    def _step(self, act: dict, malformed: bool) -> tuple[DialogueState, bool]:
        if self.done:
            raise DpwaError("session: step after the dialogue ended; call reset(seed)")
        state = self.state
        if malformed:
            self.malformed += 1
        self.system_actions += 1
        self.last_system_act = act
        self.dst.update_system(state, act)
        self.evaluator.add_system_act(act)
        if self.config.record:
            self.log.append({"speaker": "system", "act": act,
                             "belief": copy_state(state).belief, "malformed": malformed})
        user = self.user
        user_act = user.respond(act)
        self.last_user_act = user_act
        self.evaluator.add_user_act(user_act)
        self.dst.update_user(state, user_act)
        if self.system_actions >= self._cap:
            self.capped = True
            self.done = True
        elif user.done:
            self.done = True
        if self.config.record:
            self.log.append({"speaker": "user", "act": user_act})
        self._encode()
        return state, self.done

    def _encode(self) -> None:
        obs = self.obs
        obs.fill(0)
        obs[active_indices(self.state, self.db)] = 1


# --- whole runs -------------------------------------------------------------------------------

class RunningMetrics:
    """The mean metrics of a run as its episodes arrive, in constant memory: :meth:`result` is
    what :func:`aggregate` gives for the same episodes in the same order (the same sums)."""

    _MEANS = ("inform_precision", "inform_recall", "inform_f1", "book_rate")

    def __init__(self) -> None:
        self.n = 0
        self._sums = {"success": 0, "complete": 0, "turns": 0, "system_actions": 0,
                      "capped": 0, "malformed": 0}
        self._defined = {k: [0, 0] for k in self._MEANS}  # [sum, episodes defining it]

    def add(self, e: EpisodeMetrics) -> None:
        self.n += 1
        for key in self._sums:
            self._sums[key] += getattr(e, key)
        for key, acc in self._defined.items():
            v = getattr(e, key)
            if v is not None:
                acc[0] += v
                acc[1] += 1

    def result(self) -> dict:
        """Mean metrics over the episodes so far; P/R/F1 and book rate over the episodes that
        define them; DpwaError before the first."""
        n = self.n
        if n == 0:
            raise DpwaError("simulate: expected at least one dialogue")
        sums = self._sums
        mean = {k: acc[0] / acc[1] if acc[1] else None for k, acc in self._defined.items()}
        return {
            "dialogues": n,
            "success": sums["success"] / n,
            "complete": sums["complete"] / n,
            "inform_precision": mean["inform_precision"],
            "inform_recall": mean["inform_recall"],
            "inform_f1": mean["inform_f1"],
            "book_rate": mean["book_rate"],
            "turns": sums["turns"] / n,
            "system_actions": sums["system_actions"] / n,
            "capped": sums["capped"] / n,
            "malformed": sums["malformed"],
        }


def aggregate(episodes: Iterable[EpisodeMetrics]) -> dict:
    """Mean metrics over episodes; P/R/F1 and book rate over the episodes that define them."""
    running = RunningMetrics()
    for e in episodes:
        running.add(e)
    return running.result()


def run_episode(session: DialogueSession, seed: int,
                policy: Callable[[DialogueSession], tuple[DialogueState, bool]]) -> EpisodeMetrics:
    """Reset ``session`` to ``seed`` and step ``policy(session)`` until the dialogue ends."""
    session.reset(seed)
    done = False
    while not done:
        _, done = policy(session)
    return session.metrics()


def random_policy(seed: int, n_actions: int) -> Callable[[DialogueSession], tuple]:
    """Uniform vocabulary indices from ``random.Random(seed)``, stepped through the decoder."""
    rng = random.Random(seed)
    randrange = rng.randrange

    def act(session: DialogueSession) -> tuple[DialogueState, bool]:
        return session.step_index(randrange(n_actions))

    return act


def rule_policy(db: Database) -> Callable[[DialogueSession], tuple]:
    """The hand-written RulePolicy acting on the DST state directly (bypassing the vocabulary)."""
    from dpwa_cli.sim.rule_policy import RulePolicy

    policy = RulePolicy(db)

    def act(session: DialogueSession) -> tuple[DialogueState, bool]:
        if session.system_actions == 0:
            policy.reset()
        return session.step_act(policy.act(session.state))

    return act


def simulate(
    policy: str,
    n: int,
    seed: int,
    db: Database,
    vocab: ActionVocab,
    goals: GoalSource,
    *,
    config: SessionConfig | None = None,
    decoder: ActionDecoder | None = None,
    normalizer: ValueNormalizer | None = None,
    seeds: Sequence[int] | None = None,
) -> dict:
    """Mean metrics of ``n`` dialogues of the ``"rule"`` or ``"random"`` policy.

    Episode seeds are ``episode_seeds(seed, n)`` unless ``seeds`` is given (then ``n`` is
    ignored); the random policy draws its actions from ``derive_seed(episode seed, "policy")``.
    """
    if policy not in ("rule", "random"):
        raise DpwaError(f"policy: expected 'rule' or 'random', got {shown(policy)}")
    session = DialogueSession(db, vocab, decoder, goals, config, normalizer=normalizer)
    run_seeds = seeds if seeds is not None else iter_episode_seeds(seed, n)
    rule = rule_policy(session.db) if policy == "rule" else None  # the world's DB
    return aggregate(run_episode(session, s, rule or random_policy(derive_seed(s, "policy"),
                                                                     len(vocab)))
                     for s in run_seeds)


def format_act(act: Mapping) -> str:
    """One-line rendering of an act: ``Hotel-Inform(Area=east, Stars=4); general-reqmore``."""
    if not act:
        return "(empty)"
    parts = []
    for key, pairs in act.items():
        if key.startswith("general-"):
            parts.append(key)
            continue
        inner = ", ".join(s if v in ("?", "none") else f"{s}={v}" for s, v in pairs)
        parts.append(f"{key}({inner})")
    return "; ".join(parts)


def format_dialogue(log: Sequence[Mapping]) -> list[str]:
    """One readable line per turn of a recorded log (``SessionConfig(record=True)``)."""
    lines = []
    for turn, entry in enumerate(log):
        who = entry.get("speaker", "?")
        mark = " [malformed -> empty]" if entry.get("malformed") else ""
        lines.append(f"{turn:>2} {who:<6} {format_act(entry.get('act') or {})}{mark}")
    return lines


__all__ = [
    "SUCCESS_CRITERIA", "DialogueSession", "EpisodeMetrics", "RunningMetrics", "SessionConfig",
    "aggregate", "derive_seed", "entry_well_formed", "episode_seeds", "format_act",
    "format_dialogue", "iter_episode_seeds", "random_policy", "rule_policy", "run_episode",
    "simulate", "well_formed",
]
