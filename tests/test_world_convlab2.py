"""The ``convlab2`` world (ConvLab-2's agenda user and MultiWozEvaluator).

Unit tests use hand-made goals and acts on the tiny DB of fixtures/tiny_world.py; the ``peer`` tests
play ConvLab-2's rule system (../shared/peer) inside the convlab2 world, and run ConvLab-2's own
user next to :class:`Convlab2AgendaUser` act for act.
"""

from __future__ import annotations

import contextlib
import random
import sys
from pathlib import Path

import pytest

from dpwa_cli.multiwoz.db import booking_ref
from dpwa_cli.multiwoz.evaluator import Evaluator, partial_ratio
from dpwa_cli.multiwoz.goals import Goal
from dpwa_cli.sim.agenda import AgendaConfig, AgendaUser, Convlab2AgendaUser
from dpwa_cli.sim.session import DialogueSession, SessionConfig
from dpwa_cli.sim.world import WORLDS
from tests.fixtures.tiny_world import TABLES, tiny_db
from tests.fixtures.tiny_world import spec as _spec
from tests.helpers import kept_random_state, play_in_world, quiet_agent, user_lockstep

PEER = Path(__file__).resolve().parents[2] / "shared" / "peer"
CL2 = AgendaConfig(choice_any=True, notbook=True, same_ref_p=0.3)
REQMORE = {"general-reqmore": [["none", "none"]]}
BYE = {"general-bye": [["none", "none"]]}


class FixedRandom(random.Random):
    """A Random whose ``random()`` always returns ``value`` (other draws stay seeded)."""

    def __init__(self, value: float) -> None:
        super().__init__(0)
        self.value = value

    def random(self) -> float:
        return self.value


def cl2_user(goal: Goal, rng: random.Random | None = None, config: AgendaConfig = CL2):
    user = AgendaUser(tiny_db(), config)
    return user, user.reset(goal, rng or random.Random(0))


def pairs(act: dict, key: str) -> dict[str, str]:
    return dict(map(tuple, act.get(key, [])))


def hotel_goal(**kw) -> Goal:
    spec = dict(info={"area": "north"}, reqt=["phone"])
    spec.update(kw)
    return Goal(["hotel"], {"hotel": _spec(**spec)})


# --- the user ---------------------------------------------------------------------------------

def test_convlab2_switches_make_convlab2s_user() -> None:
    assert isinstance(AgendaUser(tiny_db(), CL2), Convlab2AgendaUser)
    assert type(AgendaUser(tiny_db(), AgendaConfig())) is AgendaUser
    cfg = SessionConfig(world=WORLDS["convlab2"]).agenda_config()
    assert cfg.convlab2_user and cfg.same_ref_p == 0.3


def test_opening_turn_carries_none_pair() -> None:
    _, act = cl2_user(hotel_goal(info={"area": "north", "stars": "4", "parking": "yes",
                                       "internet": "yes"}))
    got = act["Hotel-Inform"]
    assert got[0] == ["none", "none"] and len(got) == 4  # the opener takes one of four slots


def test_multi_choice_inform_pushes_choice_any() -> None:
    user, _ = cl2_user(hotel_goal())
    act = user.respond({"Hotel-Inform": [["Choice", "3"], ["Area", "north"]]})
    assert act == {"Hotel-Inform": [["Choice", "any"]]}
    # one choice, or a named entity in the same act: no "any of them"
    user, _ = cl2_user(hotel_goal())
    assert user.respond({"Hotel-Inform": [["Choice", "1"]]}) == {"Hotel-Request": [["Phone", "?"]]}
    user, _ = cl2_user(hotel_goal())
    act = user.respond({"Hotel-Inform": [["Choice", "3"]], "Hotel-Recommend": [["Name", "a house"]]})
    assert act == {"Hotel-Request": [["Phone", "?"]]}


def test_choice_any_is_off_without_its_switch() -> None:
    user, _ = cl2_user(hotel_goal(), config=AgendaConfig(notbook=True))
    assert user.respond({"Hotel-Inform": [["Choice", "3"]]}) == {"Hotel-Request": [["Phone", "?"]]}


def test_choice_zero_is_a_nooffer_and_a_goal_with_requests_gives_up() -> None:
    user, _ = cl2_user(hotel_goal())
    assert user.respond({"Hotel-Inform": [["Choice", "0"]]}) == BYE
    assert user.done and not user.complete


def test_slotless_acts_are_heard() -> None:
    user, _ = cl2_user(hotel_goal())
    assert user.respond({"Hotel-NoOffer": []}) == BYE
    # dpwa's own user does not hear it
    plain = AgendaUser(tiny_db(), AgendaConfig())
    plain.reset(hotel_goal(), random.Random(0))
    assert plain.respond({"Hotel-NoOffer": []}) != BYE


def test_nooffer_of_an_answered_domain_still_ends_it() -> None:
    user, _ = cl2_user(hotel_goal(reqt=["phone"], book={"people": "2", "day": "monday",
                                                          "stay": "1"}))
    user.respond({"Hotel-Inform": [["Phone", "01223000011"]]})
    assert not user.complete
    assert user.respond({"Hotel-NoOffer": [["Area", "north"]]}) == BYE


def test_unwanted_booking_offer_gets_notbook() -> None:
    user, _ = cl2_user(hotel_goal())
    act = user.respond({"Hotel-Inform": [["Name", "a house"]], "Booking-Inform": [["none", "none"]]})
    assert act == {"Hotel-Inform": [["NotBook", "none"]]}
    # ConvLab-2's <Domain>-OfferBook branch never fires (it tests a lower-cased key)
    user, _ = cl2_user(hotel_goal())
    assert user.respond({"Hotel-OfferBook": [["Name", "a house"]]}) == {
        "Hotel-Request": [["Phone", "?"]]}
    # a domain that books answers with its booking slots instead
    user, _ = cl2_user(hotel_goal(reqt=[], book={"people": "2", "day": "monday", "stay": "1"}))
    act = user.respond({"Booking-Inform": [["none", "none"]]})
    assert "NotBook" not in str(act)


def test_booking_book_without_ref_books_for_the_user() -> None:
    user, _ = cl2_user(hotel_goal(reqt=[], book={"people": "2", "day": "monday", "stay": "1"}))
    user.respond({"Hotel-Inform": [["Name", "a house"]]})
    assert user.respond({"Booking-Book": [["none", "none"]]}) == BYE
    assert user.complete
    # a wrong booking slot is corrected instead
    user, _ = cl2_user(hotel_goal(reqt=[], book={"people": "2", "day": "monday", "stay": "1"}))
    act = user.respond({"Booking-Book": [["People", "3"]]})
    assert act == {"Hotel-Inform": [["People", "2"]]} and not user.complete


def test_unknown_request_is_always_dontcare() -> None:
    for seed in range(5):
        user, _ = cl2_user(hotel_goal(), random.Random(seed))
        assert user.respond({"Hotel-Request": [["Stars", "?"]]}) == {
            "Hotel-Inform": [["Stars", "dontcare"]]}


def test_taxi_endpoint_is_the_place_name_or_the_domain() -> None:
    goal = Goal(["attraction", "hotel", "taxi"], {
        "attraction": _spec({"name": "big park"}, ["phone"]),
        "hotel": _spec({"area": "north"}, ["phone"]),
        "taxi": _spec({"leaveAt": "10:00"}, ["car type"]),
    })
    user, _ = cl2_user(goal)
    act = user.respond({"Attraction-Inform": [["Phone", "01223000022"]],
                        "Taxi-Request": [["Dest", "?"], ["Depart", "?"]]})
    assert pairs(act, "Taxi-Inform") == {"Dest": "the hotel", "Depart": "big park"}


def test_the_same_day_when_the_rng_fires() -> None:
    goal = Goal(["hotel", "train"], {
        "hotel": _spec({"area": "north"}, book={"day": "monday", "people": "2", "stay": "1"}),
        "train": _spec({"day": "monday", "departure": "cambridge", "destination": "ely"},
                       ["trainID"]),
    })

    def train_day(rng: random.Random) -> str:
        user, _ = cl2_user(goal, rng)
        user.respond({"Hotel-Inform": [["Name", "a house"]]})  # -> the hotel's booking slots
        act = user.respond({"Booking-Book": [["Ref", booking_ref(0)]]})
        said = pairs(act, "Train-Inform")
        while "Day" not in said:
            said.update(pairs(user.respond(REQMORE), "Train-Inform"))
        return said["Day"]

    assert train_day(FixedRandom(0.1)) == "the same day"  # 0.1 < 0.3
    assert train_day(FixedRandom(0.5)) == "monday"


def test_the_same_area_names_the_domain_said_first() -> None:
    goal = Goal(["restaurant", "hotel"], {
        "restaurant": _spec({"area": "centre", "pricerange": "cheap"}, ["phone"]),
        "hotel": _spec({"area": "centre", "pricerange": "cheap"}, ["phone"]),
    })
    user, act = cl2_user(goal, FixedRandom(0.0))
    assert pairs(act, "Restaurant-Inform") == {"none": "none", "Area": "centre", "Price": "cheap"}
    act = user.respond({"Restaurant-Inform": [["Phone", "01223000003"]]})
    assert pairs(act, "Hotel-Inform") == {
        "none": "none", "Area": "same area as the restaurant",
        "Price": "in the same price range as the restaurant"}


def test_same_references_are_deterministic_per_seed() -> None:
    goal = Goal(["restaurant", "hotel"], {
        "restaurant": _spec({"area": "centre"}, ["phone"]),
        "hotel": _spec({"area": "centre"}, ["phone"]),
    })
    said = set()
    for seed in range(40):
        runs = []
        for _ in range(2):
            user, _ = cl2_user(goal, random.Random(seed))
            runs.append(user.respond({"Restaurant-Inform": [["Phone", "01223000003"]]}))
        assert runs[0] == runs[1]
        said.add(pairs(runs[0], "Hotel-Inform")["Area"])
    assert said == {"centre", "same area as the restaurant"}


# --- the evaluator ----------------------------------------------------------------------------

def cl2_eval(goal: Goal, system_acts: list[dict], user_acts: list[dict] | None = None,
             rules: str = "convlab2") -> Evaluator:
    ev = Evaluator(tiny_db(), rules)
    ev.reset(goal)
    for i, act in enumerate(system_acts):
        if user_acts:
            ev.add_user_act(user_acts[i])
        ev.add_system_act(act)
    return ev


def booking_goal(domain: str, info: dict, book: dict) -> Goal:
    return Goal([domain], {domain: _spec(info, book=book)})


def test_train_offerbooked_ref_is_credited_hotel_offerbooked_is_not() -> None:
    train = booking_goal("train", {"day": "monday", "departure": "cambridge",
                                   "destination": "ely"}, {"people": "1"})
    ev = cl2_eval(train, [{"Train-OfferBooked": [["Ref", booking_ref(0)]]}])
    assert ev.book_rate() == 1.0 and ev.success()
    hotel = booking_goal("hotel", {"area": "north", "stars": "4"},
                         {"people": "2", "day": "monday", "stay": "1"})
    ev = cl2_eval(hotel, [{"Hotel-OfferBooked": [["Ref", booking_ref(0)]]}])
    assert ev.book_rate() == 0.0 and not ev.success()
    assert cl2_eval(hotel, [{"Hotel-OfferBooked": [["Ref", booking_ref(0)]]}],
                    rules="dpwa").book_rate() == 1.0
    ev = cl2_eval(hotel, [{"Hotel-Inform": [["Name", "a house"]]},
                          {"Booking-Book": [["Ref", booking_ref(0)]]}])
    assert ev.book_rate() == 1.0 and ev.success()


def test_book_rate_scores_the_name_but_not_the_route() -> None:
    goal = booking_goal("hotel", {"name": "b hotel", "area": "north"},
                        {"people": "2", "day": "monday", "stay": "1"})
    ev = cl2_eval(goal, [{"Hotel-Inform": [["Name", "a house"]],
                          "Booking-Book": [["Ref", booking_ref(0)]]}])
    assert ev.book_rate() == 0.5
    train = booking_goal("train", {"day": "monday", "departure": "ely", "destination": "ely"},
                         {"people": "1"})
    assert cl2_eval(train, [{"Train-Inform": [["Ref", booking_ref(0)]]}]).book_rate() == 1.0


def test_badly_formed_informs_are_false_positives() -> None:
    goal = Goal(["hotel"], {"hotel": _spec({"area": "north"}, ["phone", "postcode"])})
    good = cl2_eval(goal, [{"Hotel-Inform": [["Phone", "01223000011"], ["Post", "cb41aa"]]}])
    assert good.inform_f1() == (1.0, 1.0, 1.0)
    bad = cl2_eval(goal, [{"Hotel-Inform": [["Phone", "0122"], ["Post", "cb41aa"]]}])
    assert bad.inform_f1()[:2] == (0.5, 0.5)
    # an unrequested slot spelt alike in both forms is a false positive; others are not
    extra = cl2_eval(goal, [{"Hotel-Inform": [["Phone", "01223000011"], ["Post", "cb41aa"],
                                              ["Stars", "4"], ["Price", "cheap"]]}])
    assert extra.inform_f1()[0] == pytest.approx(2 / 3)


def test_final_goal_needs_one_row_for_info_and_heard_values() -> None:
    goal = Goal(["restaurant"], {"restaurant": _spec({"area": "centre", "food": "chinese"},
                                                     ["postcode"])})
    right = cl2_eval(goal, [{"Restaurant-Inform": [["Post", "cb13cc"]]}])
    assert right.final_goal() and right.success()
    # the postcode of a restaurant that does not meet the info: recall 1, final goal fails
    wrong = cl2_eval(goal, [{"Restaurant-Inform": [["Post", "cb11aa"]]}])
    assert wrong.inform_f1()[1] == 1.0 and not wrong.final_goal() and not wrong.success()
    # the user's heard values win over the system's last ones when connected
    wrong.reqt_values = lambda d: {"postcode": "cb13cc"}
    assert wrong.final_goal() and wrong.success()
    # heard values match fuzzily: another restaurant's phone one digit off still passes
    phone = Goal(["restaurant"], {"restaurant": _spec({"area": "centre", "food": "chinese"},
                                                      ["phone"])})
    assert cl2_eval(phone, [{"Restaurant-Inform": [["Phone", "01223000001"]]}]).final_goal()


def test_final_goal_checks_the_booked_row() -> None:
    goal = booking_goal("hotel", {"area": "north"}, {"people": "2", "day": "monday",
                                                      "stay": "1"})
    goal.spec["hotel"]["reqt"] = ["postcode"]
    informed = {"Hotel-Inform": [["Post", "cb42bb"]]}
    same = cl2_eval(goal, [informed, {"Booking-Book": [["Ref", booking_ref(1)]]}])
    assert same.final_goal() and same.success()
    other = cl2_eval(goal, [informed, {"Booking-Book": [["Ref", booking_ref(0)]]}])
    assert other.book_rate() == 1.0 and not other.final_goal() and not other.success()
    unbooked = cl2_eval(goal, [informed])
    assert unbooked.final_goal() and unbooked.book_rate() == 0.0 and not unbooked.success()


def test_partial_ratio() -> None:
    assert partial_ratio("abc", "abc") == 100
    assert partial_ratio("cb41aa", "xx cb41aa yy") == 100
    assert partial_ratio("?", "01223000011") == 0
    assert partial_ratio("", "x") == 0
    assert partial_ratio("01223000011", "01223000012") == 91


def test_convlab2_world_session_uses_convlab2_rules() -> None:
    goal = hotel_goal(reqt=[], book={"people": "2", "day": "monday", "stay": "1"})
    s = DialogueSession(tiny_db(), None, None, [goal], SessionConfig(world=WORLDS["convlab2"]))
    assert s.evaluator.rules == "convlab2" and isinstance(s.user, Convlab2AgendaUser)
    s.reset(0)
    s.step_act({"Hotel-Inform": [["Name", "a house"]]})
    s.step_act({"Hotel-OfferBooked": [["Ref", booking_ref(0)]]})
    m = s.metrics()
    assert m.complete and not m.success and m.book_rate == 0.0
    assert TABLES["hotel"][0]["name"] == "a house"


# --- ConvLab-2's rule system in the convlab2 world, and ConvLab-2's user next to ours ----------

@contextlib.contextmanager
def _cl2_importable(monkeypatch):
    """ConvLab-2 and the judges' agents on sys.path, Python 3.10's sampling, clean up after."""
    if not (PEER / "cl2_rule_agent.py").exists():
        pytest.skip(f"ConvLab-2 judge not found at {PEER}")
    pytest.importorskip("fuzzywuzzy")
    monkeypatch.setattr(sys, "path", [str(PEER / "convlab2"), str(PEER), *sys.path])
    monkeypatch.setattr(random, "sample", random.sample)
    saved = dict(sys.modules)
    import crosscheck_cl2

    if sys.version_info >= (3, 11):
        crosscheck_cl2.python310_sample()
    try:
        yield crosscheck_cl2
    finally:
        for name in set(sys.modules) - set(saved):
            if name.split(".")[0] in ("convlab2", "crosscheck_cl2", "cl2_rule_agent"):
                del sys.modules[name]


@pytest.mark.peer
@pytest.mark.mirror
@pytest.mark.slow
def test_convlab2_rule_system_succeeds_in_the_convlab2_world(mirror_dir, monkeypatch,
                                                             tmp_path) -> None:
    monkeypatch.chdir(tmp_path)  # ConvLab-2's tracker writes fuzzy_recognition.log here
    with kept_random_state(), _cl2_importable(monkeypatch):
        agent = quiet_agent("cl2_rule_agent:rule_agent", PEER)
        out = play_in_world(agent, mirror_dir, "convlab2", "goal_model_convlab2.json")
    assert out["success"] >= 0.9 and out["complete"] >= 0.9


def _lockstep(cc, agent, n: int) -> tuple[int, list]:
    """ConvLab-2's loop (its goal generator and user, ``agent`` live) with Convlab2AgendaUser
    answering every system act too (:func:`tests.helpers.user_lockstep`)."""
    from convlab2.policy.rule.multiwoz.policy_agenda_multiwoz import UserPolicyAgendaMultiWoz

    from dpwa_cli.multiwoz.db import Database

    with contextlib.redirect_stdout(sys.stderr):
        theirs = UserPolicyAgendaMultiWoz()
    db = Database.load(PEER.parent / "multiwoz" / "db")

    def step(system_act: dict | None) -> tuple[dict, bool, object]:
        before = random.getstate()
        usr = cc.list_to_dict(theirs.predict(cc.dict_to_list(system_act or {})))
        after = random.getstate()
        random.setstate(before)
        return usr, theirs.is_terminated(), after

    return user_lockstep(agent, n, theirs, step, lambda: AgendaUser(db, CL2), max_turns=40)


def _with_cl2_agent(monkeypatch, tmp_path, factory: str, lockstep, n: int) -> tuple[int, list]:
    """``lockstep(crosscheck_cl2, agent, n)`` with the judges' ``factory`` agent, in
    ``tmp_path`` (ConvLab-2 writes logs there), the global random state kept."""
    monkeypatch.chdir(tmp_path)
    with kept_random_state(), _cl2_importable(monkeypatch) as cc:
        return lockstep(cc, quiet_agent(f"cl2_rule_agent:{factory}", PEER), n)


@pytest.mark.peer
@pytest.mark.mirror
@pytest.mark.parametrize("factory", ["rule_agent", "random_agent"])
@pytest.mark.slow
def test_convlab2_user_matches_convlab2s_user_act_for_act(mirror_dir, monkeypatch, tmp_path,
                                                          factory) -> None:
    assert _with_cl2_agent(monkeypatch, tmp_path, factory, _lockstep, 40) == (40, [])


def _evaluator_lockstep(cc, agent, n: int) -> tuple[int, list]:
    """Play ``n`` dialogues of ConvLab-2's loop and score each with ConvLab-2's evaluator and
    with ``Evaluator(rules="convlab2")`` fed the same acts, goal and heard values."""
    import numpy as np
    from convlab2.dialog_agent import PipelineAgent
    from convlab2.evaluator.multiwoz_eval import MultiWozEvaluator
    from convlab2.policy.rule.multiwoz import RulePolicy

    from dpwa_cli.multiwoz.db import Database

    with contextlib.redirect_stdout(sys.stderr):
        user = PipelineAgent(None, None, RulePolicy(character="usr"), None, name="user")
        theirs = MultiWozEvaluator()
    ours = Evaluator(Database.load(PEER.parent / "multiwoz" / "db"), "convlab2")

    def rounded(x):
        return None if x is None else round(float(x), 9)

    diffs = []
    random.seed(20200202)
    np.random.seed(20200202)
    seeds = [random.randint(1, 100000) for _ in range(n)]
    for seed in seeds:
        random.seed(seed)
        np.random.seed(seed)
        agent.reset()
        user.init_session()
        live = user.policy.get_goal()
        theirs.add_goal(live)
        domains = list(user.policy.policy.goal.domains)
        ours.reset(Goal(domains, {d: {"info": dict(live[d].get("info", {})),
                                      "reqt": list(live[d].get("reqt", {})),
                                      "book": dict(live[d].get("book", {})),
                                      "fail_info": {}, "fail_book": {}} for d in domains}))
        ours.reqt_values = lambda d, live=live: {
            s: None if v == "?" else v for s, v in live[d].get("reqt", {}).items()}
        sys_list: list = []
        for turn in range(40):
            usr = user.response(sys_list)
            theirs.add_sys_da(sys_list)
            theirs.add_usr_da(usr)
            if turn:
                ours.add_system_act(cc.list_to_dict(sys_list))
            ours.add_user_act(cc.list_to_dict(usr))
            over = user.is_terminated()
            theirs.get_reward()  # it draws random numbers for taxi goals, as in the harness
            sys_list = cc.dict_to_list(agent.respond(cc.list_to_dict(usr)))
            if over:
                break
        a = (bool(theirs.task_success()), rounded(theirs.book_rate()),
             tuple(map(rounded, theirs.inform_F1())), theirs.final_goal_analyze() == 1)
        b = (ours.success(), rounded(ours.book_rate()), tuple(map(rounded, ours.inform_f1())),
             ours.final_goal())
        if a != b:
            diffs.append((seed, a, b))
    return len(seeds), diffs


@pytest.mark.peer
@pytest.mark.mirror
@pytest.mark.parametrize("factory", ["rule_agent", "random_agent"])
@pytest.mark.slow
def test_convlab2_rules_score_as_convlab2s_evaluator(mirror_dir, monkeypatch, tmp_path,
                                                     factory) -> None:
    assert _with_cl2_agent(monkeypatch, tmp_path, factory, _evaluator_lockstep, 60) == (60, [])
