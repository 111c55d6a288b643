"""A dialogue system to talk to at the act level: a trained policy (or the rule policy) with its
own tracker.

``SystemAgent.respond(user_act)`` does, per turn, exactly what the env does around the policy::

    DST.update_user(user act) -> 392-bit encoding -> greedy action -> ActionDecoder.decode
        -> DST.update_system(system act) -> the system act

so the agent's tracker sees the same states as :class:`~dpwa_cli.sim.session.DialogueSession`
(given the same DB). A vocabulary entry that some component would not understand (see
:func:`~dpwa_cli.sim.session.entry_well_formed`) is said as the empty act, as in the env, and
flagged in ``last_malformed``.

:func:`load` builds one from a training output (``models/policy/<pair>/seed<k>/``),
:func:`load_rule` from the hand-written :class:`~dpwa_cli.sim.rule_policy.RulePolicy`, and
:func:`converse` plays one dialogue of either against the agenda user (``dpwa chat``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dpwa_cli.agents.checkpoint import load_policy
from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.actions import ActionDecoder, ActionVocab, load_vocab
from dpwa_cli.multiwoz.db import Database
from dpwa_cli.multiwoz.dst import DialogueState, RuleDST, ValueNormalizer
from dpwa_cli.multiwoz.goals import Goal
from dpwa_cli.multiwoz.state import STATE_DIM, active_indices
from dpwa_cli.sim.env import SimResources
from dpwa_cli.sim.rule_policy import RulePolicy
from dpwa_cli.sim.session import (
    DialogueSession,
    SessionConfig,
    entry_well_formed,
    well_formed,
)

DEFAULT_DB_DIR = Path("data/raw/multiwoz/db")
DEFAULT_VOCAB = Path("data/vocab/actions.json")
CHECKPOINTS: tuple[str, ...] = ("best", "last")

PolicyFn = Callable[[np.ndarray], int]


def check_user_act(act: object) -> None:
    """DpwaError unless ``act`` is an act dict: ``{"Domain-Intent": [[slot, value], ...]}``."""
    ok = isinstance(act, Mapping)
    if ok:
        for key, pairs in act.items():
            if not (isinstance(key, str) and "-" in key and isinstance(pairs, (list, tuple))):
                ok = False
                break
            for pair in pairs:
                if not (isinstance(pair, (list, tuple)) and len(pair) == 2
                        and isinstance(pair[0], str) and isinstance(pair[1], str)):
                    ok = False
                    break
            if not ok:
                break
    if not ok:
        shown = repr(act)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise DpwaError(f"user act: expected {{\"Domain-Intent\": [[slot, value], ...]}}, "
                        f"got {shown}")


class SystemAgent:
    """A system policy with its own rule tracker: user act (ConvLab format) in, system act out.

    Attributes after each :meth:`respond`: ``state`` (the tracker's
    :class:`~dpwa_cli.multiwoz.dst.DialogueState`, after the system act), ``obs`` (the 392 bits
    the policy acted on), ``last_action`` (vocabulary index, or None for a rule agent without a
    vocabulary), ``last_act`` (the act said), ``last_malformed`` (the chosen entry was not
    understandable and the empty act was said instead), ``turns`` and ``malformed`` (counts in
    this dialogue). Subclasses implement :meth:`_choose`.
    """

    kind = "agent"

    def __init__(self, db: Database, normalizer: ValueNormalizer | None = None,
                 name: str = "agent") -> None:
        self.db = db
        self.name = name
        self.dst = RuleDST(normalizer or ValueNormalizer.from_database(db), db)
        self.obs = np.zeros(STATE_DIM, dtype=np.uint8)
        self.meta: dict[str, Any] = {}
        self.reset()

    def reset(self) -> None:
        """Start a new dialogue (empty tracker state)."""
        self.state: DialogueState = self.dst.init_state()
        self.obs.fill(0)
        self.last_action: int | None = None
        self.last_act: dict = {}
        self.last_malformed = False
        self.turns = 0
        self.malformed = 0

    def respond(self, user_act: dict) -> dict:
        """Track ``user_act``, choose and track the system act, and return it (act format)."""
        check_user_act(user_act)
        # Own copy: the tracker keeps the act by reference.
        act_in = {k: [[s, v] for s, v in pairs] for k, pairs in user_act.items()}
        state = self.state
        self.dst.update_user(state, act_in)
        obs = self.obs
        obs.fill(0)
        obs[active_indices(state, self.db)] = 1
        act, index, malformed = self._choose()
        self.dst.update_system(state, act)
        self.last_action = index
        self.last_act = act
        self.last_malformed = malformed
        self.turns += 1
        self.malformed += malformed
        return act

    def _choose(self) -> tuple[dict, int | None, bool]:
        """(system act, vocabulary index or None, malformed) for the current state and obs."""
        raise NotImplementedError


class PolicyAgent(SystemAgent):
    """A greedy ``obs -> vocabulary index`` policy, decoded by :class:`ActionDecoder`."""

    kind = "policy"

    def __init__(self, policy: PolicyFn, vocab: ActionVocab, db: Database, *,
                 decoder: ActionDecoder | None = None,
                 normalizer: ValueNormalizer | None = None, name: str = "policy") -> None:
        self.policy = policy
        self.vocab = vocab
        self.decoder = decoder or ActionDecoder(vocab, db)
        if len(self.decoder) != len(vocab):
            raise DpwaError(f"{name}: decoder has {len(self.decoder)} entries, "
                            f"vocabulary {len(vocab)}")
        self._entry_ok = tuple(entry_well_formed(e) for e in vocab.entries)
        self._n = len(vocab)
        super().__init__(db, normalizer, name)

    def _choose(self) -> tuple[dict, int | None, bool]:
        index = int(self.policy(self.obs))
        if not 0 <= index < self._n:
            raise DpwaError(f"{self.name}: policy chose action {index}, "
                            f"expected an index in [0, {self._n})")
        if self._entry_ok[index]:
            return self.decoder.decode(index, self.state), index, False
        return {}, index, True


class RuleAgent(SystemAgent):
    """The hand-written :class:`RulePolicy` on the agent's tracker state.

    With ``vocab`` the policy projects its acts onto the vocabulary (``RulePolicy(vocab=)``) and
    ``last_action`` is the act's index; without, ``last_action`` stays None.
    """

    kind = "rule"

    def __init__(self, db: Database, *, normalizer: ValueNormalizer | None = None,
                 vocab: ActionVocab | None = None, ask_above: int | None = None,
                 name: str = "rule") -> None:
        self.vocab = vocab
        self.policy = RulePolicy(db, ask_above=ask_above, vocab=vocab)
        super().__init__(db, normalizer, name)

    def reset(self) -> None:
        super().reset()
        self.policy.reset()

    def _choose(self) -> tuple[dict, int | None, bool]:
        act = self.policy.act(self.state)
        if not well_formed(act):
            return {}, None, True
        index = None
        if self.vocab is not None and act:
            index = self.vocab.map_act(act)[0]
        return act, index, False


# --- loading ----------------------------------------------------------------------------------

def resolve_checkpoint(policy_dir: Path, which: str = "best") -> Path:
    """``policy_dir/<which>.pt``, or ``policy_dir`` itself when it is a file."""
    path = Path(policy_dir)
    if path.is_file():
        return path
    if not path.is_dir():
        raise DpwaError(f"{path}: policy directory or checkpoint not found (train the agent first)")
    if which not in CHECKPOINTS:
        raise DpwaError(f"which: expected one of {', '.join(CHECKPOINTS)}, got {which!r}")
    ckpt = path / f"{which}.pt"
    if not ckpt.is_file():
        raise DpwaError(f"{ckpt}: checkpoint not found")
    return ckpt


def load_database(db_dir: Path) -> Database:
    """The MultiWOZ DB from ``db_dir``; DpwaError naming the directory or file if missing."""
    db_dir = Path(db_dir)
    if not db_dir.is_dir():
        raise DpwaError(f"{db_dir}: database directory not found (run the fetch stage)")
    return Database.load(db_dir)


def _load_vocab(vocab_path: Path) -> ActionVocab:
    vocab_path = Path(vocab_path)
    if not vocab_path.is_file():
        raise DpwaError(f"{vocab_path}: action vocabulary not found (run the vocab stage)")
    return load_vocab(vocab_path)


def _policy_dims(state_dict: Mapping) -> tuple[int, int]:
    """(input, output) sizes of a validated policy state_dict."""
    layers = sorted({k.rsplit(".", 1)[0] for k in state_dict}, key=int)
    return (int(state_dict[f"{layers[0]}.weight"].shape[1]),
            int(state_dict[f"{layers[-1]}.weight"].shape[0]))


def load(policy_dir: Path, *, which: str = "best", db_dir: Path = DEFAULT_DB_DIR,
         vocab_path: Path = DEFAULT_VOCAB,
         normalizer: ValueNormalizer | None = None) -> PolicyAgent:
    """The greedy agent of a training output (``<dir>/best.pt`` or ``last.pt``, or a .pt file).

    ``meta`` holds the checkpoint path, algorithm, frames and the metrics it was saved with.
    """
    ckpt = resolve_checkpoint(Path(policy_dir), which)
    vocab = _load_vocab(Path(vocab_path))
    db = load_database(Path(db_dir))
    policy, payload = load_policy(ckpt)
    n_in, n_out = _policy_dims(payload["state_dict"])
    if n_out != len(vocab):
        raise DpwaError(f"{ckpt}: policy has {n_out} actions but {vocab_path} has {len(vocab)}")
    if n_in != STATE_DIM:
        raise DpwaError(f"{ckpt}: policy reads {n_in}-bit states, expected {STATE_DIM}")
    agent = PolicyAgent(policy, vocab, db, normalizer=normalizer,
                        name=str(payload.get("algorithm", "policy")))
    agent.meta = {"checkpoint": str(ckpt), "algorithm": payload.get("algorithm"),
                  "frames": payload.get("frames"), "metrics": dict(payload.get("metrics") or {})}
    return agent


def load_rule(db_dir: Path = DEFAULT_DB_DIR, *, vocab_path: Path | None = None,
              normalizer: ValueNormalizer | None = None) -> RuleAgent:
    """The rule agent over the DB in ``db_dir`` (projected onto ``vocab_path`` when given)."""
    vocab = _load_vocab(Path(vocab_path)) if vocab_path is not None else None
    agent = RuleAgent(load_database(Path(db_dir)), normalizer=normalizer, vocab=vocab)
    agent.meta = {"algorithm": "rule"}
    return agent


# --- one simulated dialogue -------------------------------------------------------------------

def converse(agent: SystemAgent, user: SimResources | Database, goal: Goal | None, seed: int,
             max_turn: int = 40) -> tuple[list[dict], dict]:
    """One dialogue of ``agent`` against the agenda user; (log, metrics).

    ``user`` is the world the simulated user lives in (a :class:`SimResources`, or just a
    :class:`Database`). ``goal`` None plays episode ``seed`` of ``user``'s goals (the same dialogue
    as ``env.reset(seed=seed)`` with a greedy policy); a given goal is played with the user
    randomness of episode ``seed``. The session tracks the user side and the evaluator; the agent
    acts from its own tracker. The log is :func:`~dpwa_cli.sim.session.format_dialogue`'s input;
    system entries also carry ``"action"`` (``agent.last_action``). The metrics are
    :class:`~dpwa_cli.sim.session.EpisodeMetrics`' fields plus ``episode_seed``.
    """
    if isinstance(user, SimResources):
        db, normalizer = user.db, user.normalizer
        goals = [goal] if goal is not None else user.goals
    elif isinstance(user, Database):
        if goal is None:
            raise DpwaError("converse: a goal is needed when the user world is a bare Database")
        db, normalizer, goals = user, None, [goal]
    else:
        raise DpwaError(f"converse: expected SimResources or Database, got {type(user).__name__}")
    session = DialogueSession(db, None, None, goals, SessionConfig(max_turn=max_turn, record=True),
                              normalizer=normalizer)
    session.reset(int(seed))
    agent.reset()
    while not session.done:
        act = agent.respond(session.last_user_act)
        # An unusable entry: the session counts it as malformed and plays the empty act.
        session.step_act(None if agent.last_malformed else act)  # type: ignore[arg-type]
        session.log[-2]["action"] = agent.last_action
    metrics = session.metrics().as_dict()
    metrics["episode_seed"] = int(seed)
    return session.log, metrics


__all__ = [
    "CHECKPOINTS", "PolicyAgent", "RuleAgent", "SystemAgent", "check_user_act", "converse",
    "load", "load_database", "load_rule", "resolve_checkpoint",
]
