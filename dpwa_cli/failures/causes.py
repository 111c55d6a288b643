"""Why a dialogue failed: the failure causes of docs/reference.md ("Why dialogues fail"), computed
from the dialogue's acts and the evaluator's verdict.

The evaluator (:mod:`dpwa_cli.multiwoz.evaluator` with the world's rules,
:mod:`dpwa_cli.sim.worlds`) says *whether* a dialogue succeeded; this module says *why not*. It
reads the evaluator's own record (the bookings and informs it credited, under its world's rules)
one goal domain at a time, so a cause follows the rules of the world the dialogue was judged in,
and the acts of both sides for what the record does not keep (goal changes, repetitions, offered
values). Every failed dialogue gets every cause that applies, in :data:`CAUSES` order; the first
is its *primary* cause, the rest its secondary ones. A successful dialogue gets none.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.db import parse_time
from dpwa_cli.multiwoz.evaluator import Evaluator
from dpwa_cli.multiwoz.goals import Goal
from dpwa_cli.multiwoz.ontology import DOMAINS, abbr_to_full

#: the causes in precedence order (docs/reference.md): what makes success impossible first, then
#: the system's active errors, then how the dialogue ran out, then what was left undone
CAUSES: tuple[str, ...] = (
    "unscorable_goal",     # the goal requests and books nothing the evaluator scores
    "goal_change_missed",  # a failing domain's fail_info / fail_book never answered by NoOffer / NoBook
    "wrong_booking",       # a booking credited on an entity that violates the goal
    "repetition",          # the turn limit, reached while the system repeated one act
    "turn_limit",          # the turn limit (max_turn // 2 system actions)
    "user_ended",          # the user ended the dialogue before its goal was complete
    "wrong_entity",        # an offered value of a failing domain contradicts the goal
    "no_booking",          # a domain to book has no booking the evaluator credits
    "missing_inform",      # a requested slot the evaluator never saw informed
    "final_goal_unmet",    # ConvLab-2: all informed and booked, yet the values heard match no
                           # entity of the goal
)
#: identical system acts in a row that count as the system repeating itself
REPEAT_RUN = 3
_REAL = {d.capitalize(): d for d in DOMAINS}
_OFFER_INTENTS = frozenset({"Inform", "Recommend", "OfferBook", "OfferBooked"})
_DONTCARE = frozenset({"dontcare", "dont care", "don't care", "do n't care", "any"})


@dataclass(frozen=True)
class Dialogue:
    """What the causes read of one finished dialogue: the goal, the user's acts (its opening act
    first, one after each system act), the system's acts, and how it ended."""

    goal: Goal
    user_acts: Sequence[Mapping[str, list]]
    system_acts: Sequence[Mapping[str, list]]
    capped: bool     # ended by the turn cap
    complete: bool   # the user's goal was complete


@dataclass(frozen=True)
class Diagnosis:
    """The verdict and the causes of one dialogue (``causes`` in :data:`CAUSES` order; empty
    for a success)."""

    success: bool
    causes: tuple[str, ...]

    @property
    def primary(self) -> str | None:
        return self.causes[0] if self.causes else None

    @property
    def secondary(self) -> tuple[str, ...]:
        return self.causes[1:]


def diagnose(dialogue: Dialogue, evaluator: Evaluator) -> Diagnosis:
    """The causes of ``dialogue`` from ``evaluator``, which has followed it to its end (the
    session's own evaluator, under the world's rules)."""
    if evaluator.goal is not dialogue.goal and evaluator.goal != dialogue.goal:
        raise DpwaError("diagnose: the evaluator followed another goal than the dialogue's")
    if evaluator.success():
        return Diagnosis(True, ())
    goal = dialogue.goal
    verdicts = failing_domains(evaluator)
    failing = list(verdicts)
    found: set[str] = set()
    precision, recall, _ = evaluator.inform_f1()
    if recall is None and evaluator.book_rate() is None:
        found.add("unscorable_goal")
    answered = _answered_changes(dialogue)
    for d in failing:
        spec = goal.spec[d]
        if (spec.get("fail_info") and (d, "NoOffer") not in answered) or (
                spec.get("fail_book") and (d, "NoBook") not in answered):
            found.add("goal_change_missed")
    for d, (d_recall, d_book, d_final) in verdicts.items():
        booking = d_book is not None and d_book < 1
        informs = d_recall is not None and d_recall < 1
        if booking:
            found.add("wrong_booking" if d in evaluator.booked else "no_booking")
        if informs:
            found.add("missing_inform")
        if d_final is False and not (booking or informs):
            found.add("final_goal_unmet")
    if dialogue.capped:
        found.add("turn_limit")
        if longest_repeat(dialogue.system_acts) >= REPEAT_RUN:
            found.add("repetition")
    elif not dialogue.complete:
        found.add("user_ended")
    if any(wrong_offers(dialogue, d) for d in failing):
        found.add("wrong_entity")
    causes = tuple(c for c in CAUSES if c in found)
    if not causes:
        raise DpwaError(f"diagnose: a failed dialogue with no known cause under the "
                        f"{evaluator.rules} rules (recall {recall}, precision {precision}, book "
                        f"rate {evaluator.book_rate()}): a rule the causes do not know")
    return Diagnosis(False, causes)


def _single(evaluator: Evaluator, domain: str) -> Evaluator:
    """The evaluator's record judged against ``domain``'s part of the goal alone."""
    view = copy.copy(evaluator)
    view.goal = Goal([domain], {domain: evaluator.goal.spec[domain]})
    return view


def _domain_verdict(evaluator: Evaluator, domain: str
                    ) -> tuple[float | None, float | None, bool | None]:
    """(recall, book rate, final-goal check or None where the rules have none) of one domain."""
    view = _single(evaluator, domain)
    final = view.rule_set.details(view).get("final_goal")
    return view.inform_f1()[1], view.book_rate(), final


def failing_domains(evaluator: Evaluator
                    ) -> dict[str, tuple[float | None, float | None, bool | None]]:
    """The goal domains whose own part of the verdict fails (a requested slot not informed, a
    booking missing or wrong, or ConvLab-2's final-goal check, each under the world's rules),
    in goal order, with their (recall, book rate, final-goal check)."""
    out = {}
    for d in evaluator.goal.domains:
        recall, book, final = verdict = _domain_verdict(evaluator, d)
        if (recall is not None and recall < 1) or (book is not None and book < 1) \
                or final is False:
            out[d] = verdict
    return out


def _answered_changes(dialogue: Dialogue) -> set[tuple[str, str]]:
    """(domain, "NoOffer" | "NoBook") the system said, ``Booking-*`` acts for the current
    domain (the last real domain named by either side, the act's own keys first)."""
    out: set[tuple[str, str]] = set()
    cur: str | None = None
    turns = [("user", dialogue.user_acts[0])] if dialogue.user_acts else []
    for i, act in enumerate(dialogue.system_acts):
        turns.append(("system", act))
        if i + 1 < len(dialogue.user_acts):
            turns.append(("user", dialogue.user_acts[i + 1]))
    for who, act in turns:
        for key in act:
            real = _REAL.get(key.partition("-")[0])
            if real is not None:
                cur = real
        if who != "system":
            continue
        for key in act:
            da, _, intent = key.partition("-")
            if intent in ("NoOffer", "NoBook"):
                target = cur if da == "Booking" else _REAL.get(da)
                if target is not None:
                    out.add((target, intent))
    return out


def longest_repeat(acts: Sequence[Mapping]) -> int:
    """The longest run of identical consecutive acts."""
    best = run = 0
    prev: object = object()
    for act in acts:
        run = run + 1 if act == prev else 1
        best = max(best, run)
        prev = act
    return best


def contradicts(slot: str, goal_value: str, offered: str) -> bool:
    """Whether an offered value breaks a goal constraint: times as the DB reads them (leaveAt
    no earlier, arriveBy no later), "dontcare" never, others equal up to case, spaces and a
    leading "the"."""
    want, got = goal_value.strip().lower(), offered.strip().lower()
    if want in _DONTCARE or got in ("?", "none", ""):
        return False
    if slot in ("leaveAt", "arriveBy"):
        w, g = parse_time(want), parse_time(got)
        if w is not None and g is not None:
            return g < w if slot == "leaveAt" else g > w
    return _plain(want) != _plain(got)


def _plain(value: str) -> str:
    v = value[4:] if value.startswith("the ") else value
    return "".join(c for c in v.replace("center", "centre") if c.isalnum())


def wrong_offers(dialogue: Dialogue, domain: str) -> list[tuple[str, str]]:
    """(slot, offered value) of every ``<Domain>-Inform/Recommend/OfferBook/OfferBooked`` of
    ``domain`` whose value contradicts both the goal's info and its fail_info for that slot."""
    spec = dialogue.goal.spec[domain]
    info, fail = spec.get("info") or {}, spec.get("fail_info") or {}
    out = []
    for act in dialogue.system_acts:
        for key, pairs in act.items():
            da, _, intent = key.partition("-")
            if _REAL.get(da) != domain or intent not in _OFFER_INTENTS:
                continue
            for abbr, value in pairs:
                full = abbr_to_full(da, abbr)
                if full is None or full not in info:
                    continue
                wants = [info[full]] + ([fail[full]] if full in fail else [])
                if all(contradicts(full, w, value) for w in wants):
                    out.append((full, value))
    return out
