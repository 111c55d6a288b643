"""Strict evaluator on hand-made dialogues with known outcomes, and r_Human."""

from __future__ import annotations

import pytest

from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.db import booking_ref
from dpwa_cli.multiwoz.evaluator import Evaluator, HumanReward
from dpwa_cli.multiwoz.goals import Goal
from tests.fixtures.tiny_world import spec as _spec


def hotel_restaurant_goal() -> Goal:
    return Goal(["restaurant", "hotel"], {
        "restaurant": _spec({"food": "indian"}, ["phone", "address"]),
        "hotel": _spec({"area": "north", "pricerange": "cheap"},
                       book={"people": "2", "day": "monday", "stay": "2"}),
    })


def run(ev: Evaluator, goal: Goal, system_acts: list[dict], user_acts: list[dict] | None = None):
    ev.reset(goal)
    user_acts = user_acts or [{} for _ in system_acts]
    for u, s in zip(user_acts, system_acts, strict=True):
        ev.add_user_act(u)
        ev.add_system_act(s)
    return ev


RESTAURANT_INFORMED = {"Restaurant-Inform": [["Phone", "01223000002"], ["Addr", "2 east road"]]}
HOTEL_USER = {"Hotel-Inform": [["Area", "north"]]}


def test_full_success(world_db):
    ev = run(Evaluator(world_db), hotel_restaurant_goal(),
             [RESTAURANT_INFORMED, {"Booking-Book": [["Ref", booking_ref(0)]]}],
             [{"Restaurant-Inform": [["Food", "indian"]]}, HOTEL_USER])
    assert ev.booked == {"hotel": 0}
    assert ev.inform_f1() == (1.0, 1.0, 1.0)
    assert ev.book_rate() == 1.0
    assert ev.success()
    info = ev.info()
    assert info["success"] and info["domains"]["hotel"]["booked_row"] == 0


def test_wrong_booked_entity_fails(world_db):
    ev = run(Evaluator(world_db), hotel_restaurant_goal(),
             [RESTAURANT_INFORMED, {"Booking-Book": [["Ref", booking_ref(1)]]}],
             [{}, HOTEL_USER])
    assert ev.book_rate() == 0.5  # area right, pricerange wrong
    assert not ev.success()


def test_missing_inform_fails(world_db):
    ev = run(Evaluator(world_db), hotel_restaurant_goal(),
             [{"Restaurant-Inform": [["Phone", "01223000002"]]},
              {"Booking-Book": [["Ref", "00000000"]]}],
             [{}, HOTEL_USER])
    precision, recall, f1 = ev.inform_f1()
    assert (precision, recall) == (1.0, 0.5) and f1 == pytest.approx(2 / 3)
    assert ev.book_rate() == 1.0
    assert not ev.success()
    assert ev.info()["domains"]["restaurant"]["missing"] == ["address"]


@pytest.mark.parametrize("ref", ["ABCD1234", "0000000", "000000000", "00000099"])
def test_free_text_short_long_or_out_of_range_refs_book_nothing(world_db, ref):
    ev = run(Evaluator(world_db), hotel_restaurant_goal(),
             [RESTAURANT_INFORMED, {"Booking-Book": [["Ref", ref]]}], [{}, HOTEL_USER])
    assert ev.booked == {}
    assert ev.book_rate() == 0.0
    assert not ev.success()


def test_extra_informed_slot_lowers_precision(world_db):
    act = {"Restaurant-Inform": [["Phone", "01223000002"], ["Addr", "2 east road"],
                                 ["Area", "east"], ["Food", "indian"], ["Name", "curry house"],
                                 ["Choice", "1"]]}
    goal = Goal(["restaurant"], {"restaurant": _spec({"food": "indian"}, ["phone", "address"])})
    ev = run(Evaluator(world_db), goal, [act])
    # area is requestable and neither requested nor constrained: one FP; food is a constraint,
    # name/choice are not requestable.
    precision, recall, f1 = ev.inform_f1()
    assert precision == pytest.approx(2 / 3) and recall == 1.0 and f1 == pytest.approx(0.8)
    assert ev.success()  # precision does not enter success
    # Informing a domain outside the goal is a false positive too (full names: "Post").
    ev.add_system_act({"Hotel-Inform": [["Post", "cb11aa"]]})
    assert ev.inform_f1()[0] == pytest.approx(2 / 4)
    assert ev.info()["domains"]["hotel"]["extra"] == ["postcode"]


def test_book_rate_none_without_required_booking(world_db):
    goal = Goal(["restaurant"], {"restaurant": _spec({"food": "indian"}, ["phone"])})
    ev = run(Evaluator(world_db), goal, [{"Restaurant-Inform": [["Phone", "01223000002"]]}])
    assert ev.book_rate() is None and ev.success()
    # Nothing to score at all (no reqt, no booking): never a success.
    ev = run(Evaluator(world_db), Goal(["hotel"], {"hotel": _spec({"area": "north"})}),
             [{"Hotel-Inform": [["Phone", "01223000011"]]}])
    assert ev.inform_f1()[1:] == (None, None) and ev.book_rate() is None
    assert not ev.success()


def test_booking_domain_comes_from_the_same_act_and_first_booking_stands(world_db):
    # Booking-Book listed before Hotel-Inform in one act still books the hotel.
    act = {"Booking-Book": [["Ref", "00000001"]], "Hotel-Inform": [["Name", "b hotel"]]}
    ev = run(Evaluator(world_db), hotel_restaurant_goal(), [act], [{"Restaurant-Inform": []}])
    assert ev.booked == {"hotel": 1}
    ev.add_system_act({"Booking-Book": [["Ref", "00000000"]]})
    assert ev.booked == {"hotel": 1}
    # Without a current bookable domain a Booking ref books nothing.
    ev = run(Evaluator(world_db), hotel_restaurant_goal(),
             [{"Booking-Book": [["Ref", "00000000"]]}])
    assert ev.booked == {}


def test_train_refs_honour_the_route(world_db):
    goal = Goal(["train"], {"train": _spec(
        {"day": "monday", "departure": "cambridge", "destination": "ely", "leaveAt": "09:00"},
        book={"people": "1"})})
    ev = run(Evaluator(world_db), goal, [{"Train-OfferBooked": [["Ref", "00000000"]]}])
    assert ev.book_rate() == 1.0 and ev.success()
    ev = run(Evaluator(world_db), goal, [{"Train-Inform": [["Ref", "00000001"], ["Id", "TR0002"]]}])
    assert ev.booked == {"train": 1}
    assert ev.book_rate() == 0.5  # day and leaveAt right, departure and destination wrong
    assert not ev.success()
    # A later arriveBy than the goal's, or an earlier leaveAt, violates the constraint.
    late = Goal(["train"], {"train": _spec({"leaveAt": "09:45"}, book={"people": "1"})})
    booked = run(Evaluator(world_db), late, [{"Train-OfferBooked": [["Ref", "00000000"]]}])
    assert booked.book_rate() == 0.0


def test_human_reward():
    r = HumanReward()
    assert (r.step(), r.final(True), r.final(False)) == (-1.0, 80.0, -40.0)
    assert HumanReward(max_turn=10).final(True) == 20.0
    with pytest.raises(DpwaError, match="max_turn"):
        HumanReward(max_turn=0)
