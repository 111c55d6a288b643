"""The ``paper`` world (the paper's ConvLab-1 user and evaluator) and external act-level agents.

Unit tests use hand-made goals and acts on the tiny DB of fixtures/tiny_world.py; the ``peer`` test
plays the paper's own rule system (../shared/peer/convlab1) inside the paper world.
"""

from __future__ import annotations

import contextlib
import random
import sys
from pathlib import Path

import pytest

from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.evaluator import Evaluator
from dpwa_cli.multiwoz.goals import Goal
from dpwa_cli.sim.agenda import AgendaConfig, AgendaUser, PaperAgendaUser
from dpwa_cli.sim.external import load_factory, play, play_episode
from dpwa_cli.sim.session import DialogueSession, SessionConfig
from dpwa_cli.sim.world import WORLDS
from tests.fixtures.tiny_world import GOALS, TABLES, tiny_db
from tests.fixtures.tiny_world import spec as _spec
from tests.helpers import kept_random_state, play_in_world, quiet_agent, user_lockstep

PEER_CL1 = Path(__file__).resolve().parents[2] / "shared" / "peer" / "convlab1"
PAPER = AgendaConfig(time_aware=False, paper_compat=True)
REQMORE = {"general-reqmore": [["none", "none"]]}

# --- external agents ----------------------------------------------------------------------------


class InformAgent:
    """Answers every user request with the first DB row's values of that domain; else reqmore."""

    _ABBR = {"Phone": "phone", "Addr": "address", "Post": "postcode"}

    def __init__(self) -> None:
        self.resets = 0
        self.heard: list[dict] = []

    def reset(self) -> None:
        self.resets += 1

    def respond(self, user_act: dict) -> dict:
        self.heard.append(user_act)
        out: dict = {}
        for key, pairs in user_act.items():
            domain, _, intent = key.partition("-")
            if intent != "Request":
                continue
            row = TABLES[domain.lower()][0]
            out[f"{domain}-Inform"] = [[a, row[self._ABBR[a]]] for a, _ in pairs
                                       if a in self._ABBR]
        user_act.clear()  # an agent mutating its input must not reach the session
        return out or {"general-reqmore": [["none", "none"]]}


def _police_session(**kw) -> DialogueSession:
    police = [g for g in GOALS if g.domains == ["police"]]
    return DialogueSession(tiny_db(), None, None, police, SessionConfig(record=True, **kw))


def test_play_runs_the_agent_against_the_user() -> None:
    agent = InformAgent()
    session = _police_session()
    out = play(agent, session, [1, 2, 3], per_dialogue=True)
    assert agent.resets == 3
    assert out["dialogues"] == 3 and out["complete"] == 1.0 and out["success"] == 1.0
    assert [r["seed"] for r in out["per_dialogue"]] == [1, 2, 3]
    assert all(r["system_actions"] == 1 for r in out["per_dialogue"])
    # the agent cleared the act it was given; the session's log kept the user's request
    assert "Police-Request" in session.log[0]["act"]
    assert agent.heard[0] == {}


def test_play_episode_is_deterministic_and_capped() -> None:
    class Mute:
        def reset(self) -> None:
            pass

        def respond(self, user_act: dict) -> dict:
            return {"general-reqmore": [["none", "none"]]}

    m1 = play_episode(Mute(), _police_session(), 7)
    m2 = play_episode(Mute(), _police_session(), 7)
    assert m1 == m2
    assert not m1.complete and m1.capped and m1.system_actions == 20


def test_play_seeds_the_global_rngs_per_dialogue() -> None:
    class Dice:
        def reset(self) -> None:
            self.rolls = []

        def respond(self, user_act: dict) -> dict:
            self.rolls.append(random.random())
            return {"general-reqmore": [["none", "none"]]}

    a, b = Dice(), Dice()
    play_episode(a, _police_session(max_turn=6), 3)
    random.seed(12345)  # whatever the caller did to the global stream before
    play_episode(b, _police_session(max_turn=6), 3)
    assert a.rolls == b.rolls and len(set(a.rolls)) == 3
    play_episode(b, _police_session(max_turn=6), 4)
    assert a.rolls != b.rolls


def test_play_counts_malformed_acts() -> None:
    class Bad:
        def reset(self) -> None:
            pass

        def respond(self, user_act: dict) -> object:
            return "not an act"

    m = play_episode(Bad(), _police_session(max_turn=6), 0)
    assert m.malformed == m.system_actions == 3


def test_load_factory(tmp_path, monkeypatch) -> None:
    (tmp_path / "my_agents_for_test.py").write_text(
        "class A:\n    def reset(self):\n        pass\n"
        "    def respond(self, act):\n        return {}\n"
        "def make():\n    return A()\nNOT_CALLABLE = 3\n")
    monkeypatch.setattr(sys, "path", list(sys.path))
    factory = load_factory("my_agents_for_test:make", tmp_path)
    assert factory().respond({}) == {}
    for spec, words in [("no_colon", "MODULE:FACTORY"), (":make", "MODULE:FACTORY"),
                        ("nonexistent_mod_xyz:make", "cannot import"),
                        ("my_agents_for_test:missing", "no callable 'missing'"),
                        ("my_agents_for_test:NOT_CALLABLE", "no callable")]:
        with pytest.raises(DpwaError, match=words) as err:
            load_factory(spec, tmp_path)
        assert "\n" not in str(err.value)
    with pytest.raises(DpwaError, match="expected a directory"):
        load_factory("x:y", tmp_path / "absent")



# --- the paper's user -------------------------------------------------------------------------


def paper_user(goal: Goal, seed: int = 0) -> tuple[AgendaUser, dict]:
    user = AgendaUser(tiny_db(), PAPER)
    return user, user.reset(goal, random.Random(seed))


def train_goal(**info) -> Goal:
    info = {"departure": "cambridge", "destination": "ely", "day": "monday", **info}
    return Goal(["train"], {"train": _spec(info, ["trainID"], {"people": "2"})})


def test_paper_compat_makes_the_paper_user_and_the_world_asks_for_it() -> None:
    assert type(AgendaUser(tiny_db(), PAPER)) is PaperAgendaUser
    assert type(AgendaUser(tiny_db(), AgendaConfig())) is AgendaUser
    s = DialogueSession(tiny_db(), None, None, GOALS, SessionConfig(world=WORLDS["paper"]))
    assert type(s.user) is PaperAgendaUser and s.evaluator.rules == "paper"
    assert type(DialogueSession(tiny_db(), None, None, GOALS).user) is AgendaUser


@pytest.mark.parametrize("time_aware, reinformed", [(True, False), (False, True)])
def test_time_aware_switch_of_dpwa_user(time_aware: bool, reinformed: bool) -> None:
    user = AgendaUser(tiny_db(), AgendaConfig(time_aware=time_aware))
    user.reset(train_goal(arriveBy="10:00"), random.Random(0))
    while user.respond(REQMORE).get("Train-Inform") and not user.done:
        pass  # let the opening informs drain
    act = user.respond({"Train-Inform": [["Arrive", "09:50"], ["Id", "TR0001"]]})
    assert (["Arrive", "10:00"] in act.get("Train-Inform", [])) is reinformed


def test_paper_user_compares_times_with_plain_inequality() -> None:
    user, _ = paper_user(train_goal(arriveBy="10:00"))
    for _ in range(3):
        user.respond(REQMORE)
    earlier = user.respond({"Train-Inform": [["Arrive", "09:50"], ["Id", "TR0001"]]})
    assert earlier == {"Train-Inform": [["Arrive", "10:00"]]}  # earlier is still "wrong"
    assert user._goals["train"].reqt["trainID"] is None  # not heard while a correction pends
    same = user.respond({"Train-Inform": [["Arrive", "10:00"], ["Id", "TR0001"]]})
    assert user._goals["train"].reqt["trainID"] == "tr0001"
    assert "Train-Inform" in same and ["People", "2"] in same["Train-Inform"]


def test_paper_user_with_time_aware_accepts_an_earlier_arrival() -> None:
    user = AgendaUser(tiny_db(), AgendaConfig(paper_compat=True, time_aware=True))
    user.reset(train_goal(arriveBy="10:00"), random.Random(0))
    for _ in range(3):
        user.respond(REQMORE)
    act = user.respond({"Train-Inform": [["Arrive", "09:50"], ["Id", "TR0001"]]})
    assert user._goals["train"].reqt["trainID"] == "tr0001"
    assert ["Arrive", "10:00"] not in act.get("Train-Inform", [])


def test_paper_user_reads_values_through_the_db_value_list() -> None:
    goal = Goal(["hotel"], {"hotel": _spec({"type": "guesthouse"}, ["phone"])})
    user, _ = paper_user(goal)
    act = user.respond({"Hotel-Inform": [["Type", "guest house"], ["Phone", "01223000011"]]})
    assert act == {"general-bye": [["none", "none"]]} and user.complete  # matched "guesthouse"
    user, _ = paper_user(goal)
    act = user.respond({"Hotel-Inform": [["Type", "hotel"], ["Phone", "01223000011"]]})
    assert act == {"Hotel-Inform": [["Type", "guesthouse"]]} and not user.complete


def test_slotless_acts_are_invisible_and_general_acts_change_nothing() -> None:
    goal = Goal(["hotel"], {"hotel": _spec({"area": "north"}, ["phone"])})
    user, _ = paper_user(goal)
    user.respond({"Hotel-NoOffer": [["none", "none"]]})
    assert not user.done
    user.respond({"general-bye": [["none", "none"]]})
    assert not user.done
    user.respond({"Hotel-NoOffer": [["Area", "north"]]})
    assert user.done and not user.complete  # a NoOffer with a slot: no fail_info, gives up


def test_nooffer_gives_up_even_when_the_requests_were_answered() -> None:
    goal = Goal(["hotel"], {"hotel": _spec({"area": "north"}, ["phone"],
                                           {"people": "1", "day": "friday", "stay": "2"})})
    user, _ = paper_user(goal)
    user.respond({"Hotel-Inform": [["Phone", "01223000011"]]})
    assert user._goals["hotel"].reqt["phone"] == "01223000011" and not user.done
    act = user.respond({"Hotel-NoOffer": [["Area", "north"]]})
    assert act == {"general-bye": [["none", "none"]]} and user.done


def test_booking_goes_to_the_last_goal_domain_the_system_named() -> None:
    goal = Goal(["restaurant", "hotel"], {
        "restaurant": _spec({"food": "italian"}, ["phone"]),
        "hotel": _spec({"area": "north"}, book={"people": "1", "day": "friday", "stay": "2"}),
    })
    user, opening = paper_user(goal)
    assert "Restaurant-Inform" in opening  # the user named the restaurant, the system did not
    user.respond({"Booking-Book": [["Ref", "00000001"]]})
    assert not user._goals["hotel"].booked
    user.respond({"Hotel-Inform": [["Name", "a house"]], "Booking-Book": [["Ref", "x"]]})
    assert user._goals["hotel"].booked  # any Ref text; the user never checks the DB


def test_booking_book_without_ref_books_and_domain_book_is_ignored() -> None:
    goal = Goal(["hotel"], {"hotel": _spec({"area": "north"},
                                           book={"people": "1", "day": "friday", "stay": "2"})})
    user, _ = paper_user(goal)
    user.respond({"Hotel-Book": [["Ref", "00000001"]]})
    assert not user._goals["hotel"].booked
    user.respond({"Hotel-Inform": [["Area", "north"]], "Booking-Book": [["People", "1"]]})
    assert user.complete and user.done
    user, _ = paper_user(goal)
    user.respond({"Hotel-Inform": [["Area", "north"]], "Booking-Book": [["People", "3"]]})
    assert not user._goals["hotel"].booked  # a contradicted booking slot refuses it


def test_offerbooked_books_for_the_user() -> None:
    user, _ = paper_user(train_goal(leaveAt="09:00"))
    user.respond({"Train-OfferBooked": [["Ref", "abc"], ["Id", "TR0001"]]})
    assert user.complete


def test_any_nobook_key_refuses_the_current_domains_booking() -> None:
    goal = Goal(["restaurant", "hotel"], {
        "restaurant": _spec({"food": "italian"}, book={"people": "2", "day": "monday",
                                                        "time": "18:00"}),
        "hotel": _spec({"area": "north"}, ["phone"]),
    })
    user, _ = paper_user(goal)
    user.respond({"Hotel-NoBook": [["Ref", "none"]], "Restaurant-Inform": [["Name", "x"]]})
    assert user.done and not user.complete  # the refusal went to the restaurant


def test_nobook_ends_the_dialogue_even_after_the_booking() -> None:
    goal = Goal(["restaurant", "hotel"], {
        "restaurant": _spec({"food": "italian"}, book={"people": "2", "day": "monday",
                                                        "time": "18:00"}),
        "hotel": _spec({"area": "north"}, ["phone"]),
    })
    user, _ = paper_user(goal)
    user.respond({"Restaurant-Inform": [["Food", "italian"]], "Booking-Book": [["Ref", "1"]]})
    assert user._goals["restaurant"].booked and not user.done
    user.respond({"Restaurant-Inform": [["Name", "x"]], "Booking-NoBook": [["Day", "monday"]]})
    assert user.done and not user.complete


def test_next_requests_are_pushed_over_a_fresh_booking_answer() -> None:
    goal = Goal(["restaurant"], {"restaurant": _spec(
        {"food": "italian"}, ["phone"], {"people": "2", "day": "monday", "time": "18:00"})})
    paper, _ = paper_user(goal)
    dpwa = AgendaUser(tiny_db(), AgendaConfig())
    dpwa.reset(goal, random.Random(0))
    for user in (paper, dpwa):
        user.respond({"Restaurant-Inform": [["Name", "pizza place"]]})
    ask = {"Booking-Request": [["People", "?"]]}
    assert paper.respond(ask) == {"Restaurant-Request": [["Phone", "?"]]}  # answer deferred
    assert dpwa.respond(ask) == {"Restaurant-Inform": [["People", "2"]]}


def test_train_day_counts_as_a_booking_slot() -> None:
    goal = Goal(["train"], {"train": _spec({"day": "monday"}, ["trainID"])})
    user, opening = paper_user(goal)
    # a pending day inform is no "info", so the requests go on top of it at once
    assert opening == {"Train-Request": [["Id", "?"]]}
    dpwa = AgendaUser(tiny_db(), AgendaConfig())
    assert dpwa.reset(goal, random.Random(0)) == {"Train-Inform": [["Day", "monday"]]}
    act = user.respond({"Train-Inform": [["Id", "TR0001"]]})
    assert user.complete and act == {"general-bye": [["none", "none"]]}


def test_paper_user_says_dont_care_the_papers_way() -> None:
    goal = Goal(["hotel"], {"hotel": _spec({"area": "north"}, ["phone"])})
    said = set()
    for seed in range(20):
        user, _ = paper_user(goal, seed)
        said.update(v for _, v in user.respond({"Hotel-Request": [["Stars", "?"]]}).get(
            "Hotel-Inform", []))
    assert said == {"don't care"}


# --- the paper's evaluator --------------------------------------------------------------------

def paper_eval(goal: Goal, turns: list[dict], rules: str = "paper") -> Evaluator:
    ev = Evaluator(tiny_db(), rules)
    ev.reset(goal)
    ev.add_user_act({f"{goal.domains[0].capitalize()}-Inform": [["none", "none"]]})
    for act in turns:
        ev.add_system_act(act)
        ev.add_user_act(REQMORE)
    return ev


def test_offerbooked_ref_is_not_credited_by_the_paper_evaluator() -> None:
    goal = train_goal(leaveAt="09:00")
    acts = [{"Train-OfferBooked": [["Ref", "00000000"], ["Id", "TR0001"]]}]
    assert paper_eval(goal, acts).book_rate() == 0.0
    assert not paper_eval(goal, acts).success()
    assert paper_eval(goal, acts, "dpwa").success()
    for key in ("Train-OfferBook", "Train-Inform"):
        ev = paper_eval(goal, [{key: [["Ref", "00000000"], ["Id", "TR0001"]]}])
        assert ev.booked == {"train": 0} and ev.success()


def test_booking_book_ref_credits_the_current_domain_key_by_key() -> None:
    goal = Goal(["restaurant"], {"restaurant": _spec({"food": "indian"}, book={"people": "2"})})
    ok = paper_eval(goal, [{"Restaurant-Inform": [["Name", "curry house"]],
                            "Booking-Book": [["Ref", "00000001"]]}])
    assert ok.booked == {"restaurant": 1} and ok.book_rate() == 1.0 and ok.success()
    assert paper_eval(goal, [{"Booking-Book": [["Ref", "0000001"]]}]).booked == {}  # 7 digits
    # the opening user act is unseen: nothing names the restaurant before this Booking-Book
    first = {"Booking-Book": [["Ref", "00000001"]], "Restaurant-Inform": [["Name", "x"]]}
    assert paper_eval(goal, [first]).booked == {}
    assert paper_eval(goal, [first], "dpwa").booked == {"restaurant": 1}
    assert paper_eval(goal, [{"Restaurant-Book": [["Ref", "00000001"]]}]).booked == {}


def test_paper_book_rate_ignores_the_route_and_name() -> None:
    goal = train_goal(leaveAt="10:00")  # TR0002 runs ely -> cambridge at 10:30 on monday
    acts = [{"Train-OfferBook": [["Ref", "00000001"]]}]
    assert paper_eval(goal, acts).book_rate() == 1.0
    assert paper_eval(goal, acts, "dpwa").book_rate() == 0.5
    named = Goal(["hotel"], {"hotel": _spec({"name": "b hotel"}, book={"people": "1"})})
    booked = paper_eval(named, [{"Hotel-Inform": [["Name", "a house"]],
                                 "Booking-Book": [["Ref", "00000000"]]}])
    assert booked.book_rate() is None and not booked.success()  # nothing left to score
    assert paper_eval(named, []).book_rate() == 0.0


def test_paper_false_positives_only_for_names_spelt_like_abbreviations() -> None:
    goal = Goal(["restaurant"], {"restaurant": _spec({"food": "indian"}, ["phone"])})
    addr = paper_eval(goal, [{"Restaurant-Inform": [["Phone", "1"], ["Addr", "2 east road"]]}])
    assert addr.inform_f1() == (1.0, 1.0, 1.0)  # "address" is never a false positive
    assert paper_eval(goal, [{"Restaurant-Inform": [["Phone", "1"], ["Addr", "x"]]}],
                      "dpwa").inform_f1()[0] == 0.5
    area = paper_eval(goal, [{"Restaurant-Inform": [["Phone", "1"], ["Area", "east"]]}])
    assert area.inform_f1()[0] == 0.5
    none = paper_eval(goal, [{"Restaurant-Inform": [["Addr", "x"]]}])
    assert none.inform_f1() == (0.0, 0.0, 0.0) and not none.success()


def test_paper_world_session_scores_with_the_paper_rules() -> None:
    goal = train_goal(leaveAt="09:00")
    s = DialogueSession(tiny_db(), None, None, [goal], SessionConfig(world=WORLDS["paper"]))
    s.reset(0)
    while not s.done:
        s.step_act({"Train-OfferBooked": [["Ref", "00000000"], ["Id", "TR0001"]]})
    m = s.metrics()
    assert m.complete and not m.success and m.book_rate == 0.0


# --- the paper's rule system in the paper world -----------------------------------------------

@contextlib.contextmanager
def _cl1_importable(monkeypatch):
    """The judge harness's shims (nltk stub, Python 3.10 sampling) and the tree on sys.path."""
    if not (PEER_CL1 / "cl1_rule_agent.py").exists():
        pytest.skip(f"ConvLab-1 judge not found at {PEER_CL1}")
    monkeypatch.setattr(sys, "path", [str(PEER_CL1 / "tree"), str(PEER_CL1), *sys.path])
    monkeypatch.setattr(random, "sample", random.sample)
    for name in ("nltk", "nltk.stem", "nltk.stem.porter"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    saved = dict(sys.modules)
    import crosscheck_cl1

    if sys.version_info >= (3, 11):
        crosscheck_cl1.python310_sample()
    crosscheck_cl1.install_nltk_stub()
    try:
        yield
    finally:
        for name in set(sys.modules) - set(saved):
            if name.split(".")[0] in ("convlab", "nltk", "crosscheck_cl1", "cl1_rule_agent"):
                del sys.modules[name]


@pytest.mark.peer
@pytest.mark.mirror
@pytest.mark.slow
def test_paper_rule_system_completes_in_the_paper_world(mirror_dir, monkeypatch) -> None:
    with _cl1_importable(monkeypatch):
        agent = quiet_agent("cl1_rule_agent:rule_agent", PEER_CL1)
        out = play_in_world(agent, mirror_dir, "paper", "goal_model_convlab1.json")
    assert out["complete"] >= 0.95 and out["success"] >= 0.9
    assert out["capped"] == 0.0


def _lockstep(agent, n: int, db_dir: Path) -> tuple[int, list]:
    """The paper's loop (its goal generator and user, ``agent`` live) with PaperAgendaUser
    answering every system act too (:func:`tests.helpers.user_lockstep`)."""
    from convlab.modules.policy.user.multiwoz.policy_agenda_multiwoz import (
        UserPolicyAgendaMultiWoz,
    )

    from dpwa_cli.multiwoz.db import Database

    with contextlib.redirect_stdout(sys.stderr):
        paper = UserPolicyAgendaMultiWoz(max_goal_num=0)
    db = Database.load(db_dir).with_routes(False)

    def step(system_act: dict | None) -> tuple[dict, bool, object]:
        before = random.getstate()
        sys_in = "null" if system_act is None else {k: [list(p) for p in v]
                                                    for k, v in system_act.items()}
        usr, over, _ = paper.predict(None, sys_in)
        after = random.getstate()
        random.setstate(before)
        return usr, over, after

    return user_lockstep(agent, n, paper, step, lambda: AgendaUser(db, PAPER))


@pytest.mark.peer
@pytest.mark.mirror
@pytest.mark.parametrize("factory", ["rule_agent", "random_agent"])
@pytest.mark.slow
def test_paper_user_matches_the_papers_user_act_for_act(mirror_dir, monkeypatch,
                                                        factory) -> None:
    with kept_random_state(), _cl1_importable(monkeypatch):
        agent = quiet_agent(f"cl1_rule_agent:{factory}", PEER_CL1)
        n, diffs = _lockstep(agent, 40, mirror_dir / "db")
    assert n == 40 and diffs == []
