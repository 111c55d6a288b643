"""The failure causes (docs/reference.md, "Why dialogues fail") on constructed dialogues: each
cause where it is the primary one, in each world whose evaluator rules change the verdict, and
the recording of real simulated dialogues."""

from __future__ import annotations

import pytest

import dpwa_cli.sim.worlds  # noqa: F401  (registers the paper and convlab2 evaluator rules)
from dpwa_cli.failures.causes import CAUSES, REPEAT_RUN, Dialogue, diagnose, longest_repeat
from dpwa_cli.multiwoz.db import booking_ref
from dpwa_cli.multiwoz.evaluator import Evaluator
from dpwa_cli.multiwoz.goals import Goal
from tests.fixtures.tiny_world import spec

WORLDS = ("dpwa", "paper", "convlab2")
REQMORE = {"general-reqmore": [["none", "none"]]}
WELCOME = {"general-welcome": [["none", "none"]]}


def judge(db, rules: str, goal: Goal, system: list[dict], user: list[dict] | None = None,
          capped: bool = False, complete: bool = True):
    """The diagnosis of a constructed dialogue, the evaluator following it in the session's
    order (the user's opening act, then each system act and the user's reply)."""
    user = user if user is not None else [{}] * (len(system) + 1)
    ev = Evaluator(db, rules)
    ev.reset(goal)
    ev.add_user_act(user[0])
    for s, u in zip(system, user[1:], strict=True):
        ev.add_system_act(s)
        ev.add_user_act(u)
    return diagnose(Dialogue(goal, user, system, capped, complete), ev)


def restaurant(reqt=("address",), book=None, **parts) -> Goal:
    return Goal(["restaurant"], {"restaurant": spec({"food": "italian", "area": "centre"},
                                                     list(reqt), book, **parts)})


HOTEL = Goal(["hotel"], {"hotel": spec({"area": "north", "name": "a house"},
                                       book={"people": "1", "day": "friday", "stay": "2"})})
PIZZA = {"Restaurant-Inform": [["Name", "pizza place"], ["Addr", "1 main street"]]}


def test_causes_are_unique_and_a_success_has_none(world_db):
    assert len(set(CAUSES)) == len(CAUSES)
    for world in WORLDS:
        d = judge(world_db, world, restaurant(), [PIZZA])
        assert d.success and d.causes == () and d.primary is None


@pytest.mark.parametrize("world", WORLDS)
def test_unscorable_goal(world_db, world):
    """Nothing requested, nothing booked: no evaluator can score it, so it fails everywhere."""
    goal = Goal(["attraction"], {"attraction": spec({"type": "museum"})})
    d = judge(world_db, world, goal, [{"Attraction-Inform": [["Name", "museum one"]]}])
    assert not d.success and d.primary == "unscorable_goal"


@pytest.mark.parametrize("world", WORLDS)
def test_goal_change_missed(world_db, world):
    """A fail_info the system never answered with NoOffer; answered, the cause goes."""
    goal = restaurant(fail_info={"food": "thai", "area": "centre"})
    d = judge(world_db, world, goal, [REQMORE, WELCOME, REQMORE], capped=True, complete=False)
    assert d.primary == "goal_change_missed"
    assert d.secondary == ("turn_limit", "missing_inform")
    answered = [{"Restaurant-NoOffer": [["Food", "thai"]]}, REQMORE, {"general-bye": []}]
    d = judge(world_db, world, goal, answered, capped=True, complete=False)
    assert d.primary == "turn_limit" and "goal_change_missed" not in d.causes


@pytest.mark.parametrize("world", WORLDS)
def test_goal_change_of_a_booking_answered_through_the_current_domain(world_db, world):
    """``Booking-NoBook`` answers the fail_book of the current domain (the last one named)."""
    book = {"people": "2", "day": "monday", "time": "18:00"}
    goal = restaurant(reqt=(), book=book, fail_book={**book, "time": "20:00"})
    nobook = [{"Booking-NoBook": [["Time", "20:00"]]}]
    user = [{"Restaurant-Inform": [["Food", "italian"]]}, {}]
    assert "goal_change_missed" not in judge(world_db, world, goal, nobook, user,
                                             complete=False).causes
    other = [{"Hotel-Inform": [["Area", "north"]]}, {}]  # the current domain is the hotel
    d = judge(world_db, world, goal, nobook, other, complete=False)
    assert d.primary == "goal_change_missed" and "no_booking" in d.causes


@pytest.mark.parametrize(("world", "primary"), [("dpwa", "wrong_booking"), ("paper", None),
                                                ("convlab2", "wrong_booking")])
def test_wrong_booking(world_db, world, primary):
    """The booked hotel is in the right area but is not the named one: dpwa and ConvLab-2
    score the name, the paper's evaluator does not (a success there)."""
    book = {"Hotel-Inform": [["Name", "b hotel"]], "Booking-Book": [["Ref", booking_ref(1)]]}
    d = judge(world_db, world, HOTEL, [book], [{"Hotel-Inform": [["Area", "north"]]}, {}])
    assert d.primary == primary
    if primary:  # it was offered too
        assert d.secondary == ("wrong_entity",)


@pytest.mark.parametrize("world", WORLDS)
def test_repetition_and_the_turn_limit(world_db, world):
    goal = restaurant()
    loop = [REQMORE] * REPEAT_RUN
    d = judge(world_db, world, goal, loop, capped=True, complete=False)
    assert d.primary == "repetition" and d.secondary == ("turn_limit", "missing_inform")
    varied = [REQMORE, WELCOME] * REPEAT_RUN
    assert longest_repeat(varied) == 1
    d = judge(world_db, world, goal, varied, capped=True, complete=False)
    assert d.primary == "turn_limit" and d.secondary == ("missing_inform",)


@pytest.mark.parametrize("world", WORLDS)
def test_user_ended(world_db, world):
    """The user says bye before its goal is complete, before the cap (it gave up)."""
    d = judge(world_db, world, restaurant(), [{"Restaurant-NoOffer": [["Food", "italian"]]}],
              capped=False, complete=False)
    assert d.primary == "user_ended" and d.secondary == ("missing_inform",)


@pytest.mark.parametrize(("world", "primary"), [("dpwa", None), ("paper", None),
                                                ("convlab2", "wrong_entity")])
def test_wrong_entity(world_db, world, primary):
    """The system offers the Chinese restaurant's address for an Italian goal: only ConvLab-2's
    final-goal check sees that the address is not an Italian restaurant's."""
    wok = {"Restaurant-Inform": [["Food", "chinese"], ["Addr", "3 market hill"]]}
    d = judge(world_db, world, restaurant(), [wok])
    assert d.primary == primary
    if primary:  # the final-goal check fails too; the offer says why
        assert d.secondary == ("final_goal_unmet",)


@pytest.mark.parametrize(("world", "primary"), [("dpwa", None), ("paper", "no_booking"),
                                                ("convlab2", "no_booking")])
def test_no_booking(world_db, world, primary):
    """A ``Hotel-OfferBooked`` Ref books in dpwa's evaluator, in neither ConvLab's."""
    offer = {"Hotel-OfferBooked": [["Ref", booking_ref(0)], ["Name", "a house"]]}
    d = judge(world_db, world, HOTEL, [offer], [{"Hotel-Inform": [["Area", "north"]]}, {}])
    assert d.primary == primary


@pytest.mark.parametrize(("world", "primary"), [("dpwa", None), ("paper", None),
                                                ("convlab2", "missing_inform")])
def test_missing_inform(world_db, world, primary):
    """A hotel phone that is not 11 digits: informed for dpwa and the paper, badly formed (so
    never informed) for ConvLab-2."""
    goal = Goal(["hotel"], {"hotel": spec({"area": "north"}, ["phone"])})
    d = judge(world_db, world, goal, [{"Hotel-Inform": [["Phone", "0122"]]}])
    assert d.primary == primary
    unsaid = judge(world_db, world, restaurant(reqt=("address", "phone")), [PIZZA])
    assert unsaid.primary == "missing_inform" and unsaid.secondary == ()


@pytest.mark.parametrize(("world", "primary"), [("dpwa", None), ("paper", None),
                                                ("convlab2", "final_goal_unmet")])
def test_final_goal_unmet(world_db, world, primary):
    """The address heard is the Chinese restaurant's, no constraint is contradicted by what was
    said: only ConvLab-2's final-goal check fails it."""
    d = judge(world_db, world, restaurant(), [{"Restaurant-Inform": [["Addr", "3 market hill"]]}])
    assert d.primary == primary and d.secondary == ()



# --- recording real dialogues -------------------------------------------------------------------

def test_recording_changes_no_number_and_every_failure_has_one_primary(res, tmp_path):
    """The random policy in the tiny world, through the env with and without the recorder: the
    same summary; every failed dialogue has exactly one primary cause, every success none; the
    table round-trips."""
    import numpy as np

    from dpwa_cli.agents.evaluation import run_episodes
    from dpwa_cli.failures import table
    from dpwa_cli.failures.record import DialogueRecorder
    from dpwa_cli.sim.env import MultiWozEnv

    seeds = list(range(100, 160))

    def policy_of(seed):  # a deterministic random policy per dialogue (reset by the seeds list)
        rng = np.random.default_rng(seed)
        return lambda _obs: int(rng.integers(len(res.vocab)))

    plain = run_episodes(policy_of(7), MultiWozEnv(resources=res), seeds)
    env = DialogueRecorder(MultiWozEnv(resources=res))
    recorded = run_episodes(policy_of(7), env, seeds)
    assert recorded == plain
    rows = table.rows_of(env.played, 3, "dpwa", 100)
    assert [r["goal"] for r in rows] == list(range(60))
    assert sum(r["success"] for r in rows) / len(rows) == plain["success"]
    assert any(not r["success"] for r in rows)
    for r in rows:
        assert (r["cause"] is None) == r["success"] and (r["secondary"] == [] or r["cause"])
        assert r["cause"] not in r["secondary"]
    path = tmp_path / "d.parquet"
    table.write(path, rows)
    assert table.read(path).to_pylist() == rows


def test_rule_and_random_baselines_recorded_in_each_world(res):
    """``play_recorded`` gives the same metrics as ``run_episode`` (rule and random policies),
    in every world."""
    from dataclasses import replace

    from dpwa_cli.failures.record import play_recorded
    from dpwa_cli.sim.session import derive_seed, random_policy, rule_policy, run_episode
    from dpwa_cli.sim.worlds import get_world

    for world in ("paper", "convlab2"):
        world_res = replace(res, world=get_world(world))
        session = world_res.session()
        for name in ("rule", "random"):
            for s in range(20):
                def policy(s=s, name=name, db=session.db):
                    return (rule_policy(db) if name == "rule"
                            else random_policy(derive_seed(s, "policy"), len(res.vocab)))
                played = play_recorded(session, s, policy())
                assert played.metrics == run_episode(session, s, policy())
                assert played.diagnosis.success == played.metrics.success


def test_a_bad_table_is_named(tmp_path):
    from dpwa_cli.errors import DpwaError
    from dpwa_cli.failures import table

    with pytest.raises(DpwaError, match="not found"):
        table.read(tmp_path / "none.parquet")
    (tmp_path / "bad.parquet").write_bytes(b"PAR1 not parquet")
    with pytest.raises(DpwaError, match="bad.parquet: corrupt per-dialogue table"):
        table.read(tmp_path / "bad.parquet")
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"seed": [0]}), tmp_path / "other.parquet")
    with pytest.raises(DpwaError, match="other.parquet: not a per-dialogue table"):
        table.read(tmp_path / "other.parquet")
    row = {"seed": 0, "world": "paper", "goal": 0, "domains": ["hotel"], "success": False,
           "complete": False, "inform_precision": None, "inform_recall": None, "book_rate": 0.0,
           "turns": 41, "system_actions": 20, "capped": True, "cause": "bored",
           "secondary": []}
    table.write(tmp_path / "cause.parquet", [row])
    with pytest.raises(DpwaError, match="cause 'bored': expected one of unscorable_goal"):
        table.read(tmp_path / "cause.parquet")
