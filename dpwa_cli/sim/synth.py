"""Synthetic dialogues in the ConvLab format: a system policy against the agenda user.

Each dialogue is one :class:`~dpwa_cli.sim.session.DialogueSession` episode recorded turn by
turn. The output loads with :func:`dpwa_cli.data.convlab.load_split` and can serve as a split
for the preprocess stage:

* ``goal``: the ConvLab goal layout (every real domain present, ``{}`` when unused; domains of
  the goal first, in the order the user pursues them), plus ``topic: {}`` and ``message: []``;
* ``log``: alternating user / system turns, each with ``text`` (a one-line rendering of the act),
  ``dialog_act``, ``span_info: []`` and ``metadata`` (``{}`` on user turns; on system turns the
  belief state of our DST after that system act, in ConvLab's metadata layout, bookings as
  ``booked: [{"name"|"trainID": ..., "reference": ...}]``);
* the log ends with a system turn, like MultiWOZ: the policy's reply to the user's closing act
  (the rule policy answers bye with ``general-bye``; the random policy always gets
  ``general-bye`` there). It is outside the simulated episode (the user has left).

Dialogue ids are ``SYN00000``, ``SYN00001``, ...; episode ``i`` plays ``episode_seeds(seed,
n)[i]``, so the output is a pure function of the arguments.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from pathlib import Path

from dpwa_cli.data.convlab import save_split
from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.actions import ActionVocab
from dpwa_cli.multiwoz.db import Database
from dpwa_cli.multiwoz.dst import ValueNormalizer
from dpwa_cli.multiwoz.goals import Goal
from dpwa_cli.multiwoz.ontology import DOMAINS
from dpwa_cli.sim.session import (
    DialogueSession,
    GoalSource,
    SessionConfig,
    derive_seed,
    episode_seeds,
    format_act,
    well_formed,
)

POLICIES: tuple[str, ...] = ("rule", "random")

# ConvLab/MultiWOZ metadata layout: domain -> (book keys, semi keys), in the data's order.
METADATA_LAYOUT: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "taxi": (("booked",), ("leaveAt", "destination", "departure", "arriveBy")),
    "police": (("booked",), ()),
    "restaurant": (("booked", "people", "day", "time"), ("food", "pricerange", "name", "area")),
    "hospital": (("booked",), ("department",)),
    "hotel": (("booked", "people", "day", "stay"),
              ("name", "area", "parking", "pricerange", "stars", "internet", "type")),
    "attraction": (("booked",), ("type", "name", "area")),
    "train": (("booked", "people"), ("leaveAt", "destination", "day", "arriveBy", "departure")),
}
_BYE = {"general-bye": [["none", "none"]]}


def metadata(belief: Mapping[str, Mapping], db: Database) -> dict:
    """Our belief state (``ontology.BELIEF`` shape) in ConvLab's metadata layout."""
    out: dict = {}
    for domain, (book_keys, semi_keys) in METADATA_LAYOUT.items():
        parts = belief[domain]
        ours = {**parts["book"], **parts["semi"]}
        book: dict = {}
        for k in book_keys:
            if k == "booked":
                book[k] = [_booked_entry(domain, b, db) for b in parts["book"].get("booked", [])]
            else:
                book[k] = ours.get(k, "")
        out[domain] = {"book": book, "semi": {k: ours.get(k, "") for k in semi_keys}}
    return out


def _booked_entry(domain: str, booked: Mapping, db: Database) -> dict:
    entry: dict = {}
    row = booked.get("row", -1)
    if isinstance(row, int) and 0 <= row < db.size(domain):
        key = "trainID" if domain == "train" else "name"
        value = db.record(domain, row).get(key)
        if isinstance(value, str):
            entry[key] = value
    entry["reference"] = str(booked.get("reference", ""))
    return entry


def goal_layout(goal: Goal) -> dict:
    """A goal in the MultiWOZ/ConvLab layout (all real domains; unused ones ``{}``)."""
    out: dict = {}
    for d in [*goal.domains, *(d for d in DOMAINS if d not in goal.domains)]:
        s = goal.spec.get(d)
        out[d] = {} if not s else {
            "info": dict(s["info"]), "reqt": list(s["reqt"]), "book": dict(s["book"]),
            "fail_info": dict(s["fail_info"]), "fail_book": dict(s["fail_book"]),
        }
    out["topic"] = {}
    out["message"] = []
    return out


def _turn(act: dict, meta: dict) -> dict:
    return {"text": format_act(act) if act else "", "dialog_act": act, "span_info": [],
            "metadata": meta}


def synthesise(
    n: int,
    seed: int,
    db: Database,
    vocab: ActionVocab | None = None,
    goal_model: GoalSource | None = None,
    policy: str = "rule",
    *,
    max_turn: int = 40,
    normalizer: ValueNormalizer | None = None,
) -> dict[str, dict]:
    """``n`` ConvLab dialogues of ``policy`` ("rule"; "random" needs ``vocab``) against the agenda
    user, goals from ``goal_model`` (a GoalModel or a fixed list of goals)."""
    if policy not in POLICIES:
        raise DpwaError(f"policy: expected one of {', '.join(POLICIES)}, got {policy!r}")
    if goal_model is None:
        raise DpwaError("synthesise: expected a goal model or a list of goals")
    if policy == "random" and vocab is None:
        raise DpwaError("synthesise: the random policy needs an action vocabulary")
    if n < 0:
        raise DpwaError(f"n: expected a non-negative number of dialogues, got {n}")
    session = DialogueSession(db, vocab, None, goal_model,
                              SessionConfig(max_turn=max_turn, record=True),
                              normalizer=normalizer)
    rule = None
    if policy == "rule":
        from dpwa_cli.sim.rule_policy import RulePolicy

        rule = RulePolicy(db)
    out: dict[str, dict] = {}
    for i, ep in enumerate(episode_seeds(seed, n)):
        session.reset(ep)
        done = False
        if rule is not None:
            rule.reset()
            while not done:
                _, done = session.step_act(rule.act(session.state))
            closing = rule.act(session.state)
        else:
            rng = random.Random(derive_seed(ep, "policy"))
            while not done:
                _, done = session.step_index(rng.randrange(len(vocab)))
            closing = _BYE
        if not well_formed(closing):
            closing = _BYE
        log = []
        for entry in session.log:
            if entry["speaker"] == "user":
                log.append(_turn(entry["act"], {}))
            else:
                log.append(_turn(entry["act"], metadata(entry["belief"], db)))
        session.dst.update_system(session.state, closing)
        log.append(_turn(closing, metadata(session.state.belief, db)))
        out[f"SYN{i:05d}"] = {"goal": goal_layout(session.goal), "log": log}
    return out


def save(dialogues: Mapping[str, dict], path: Path) -> None:
    """Write synthetic dialogues as a ConvLab split (``.json.zip`` or ``.json``), atomically."""
    save_split(dialogues, path)
