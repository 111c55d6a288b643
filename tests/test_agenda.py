"""Agenda user: one reaction per system intent, the stack/pop rules, turn cap, malformed acts,
determinism; plus the rule-policy loop on the mirror (sampled and human goals)."""

from __future__ import annotations

import random

import pytest

from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.goals import Goal
from dpwa_cli.sim.agenda import AgendaConfig, AgendaUser
from tests.fixtures.tiny_world import spec as _spec

REQMORE = {"general-reqmore": [["none", "none"]]}
BYE = {"general-bye": [["none", "none"]]}


def user_for(db, goal: Goal, seed: int = 0, **config) -> tuple[AgendaUser, dict]:
    user = AgendaUser(db, AgendaConfig(**config))
    return user, user.reset(goal, random.Random(seed))


def slots(act: dict, key: str) -> dict[str, str]:
    return dict(map(tuple, act.get(key, [])))


def hotel_goal(**kw) -> Goal:
    spec = dict(info={"area": "east", "stars": "4"}, reqt=["phone", "postcode"])
    spec.update(kw)
    return Goal(["hotel"], {"hotel": _spec(**spec)})


# --- opening and pop rules ------------------------------------------------------------------

def test_opening_informs_first_domain_with_abbreviations(world_db):
    goal = Goal(["restaurant", "hotel"], {
        "restaurant": _spec({"food": "thai", "area": "centre"}, ["phone"]),
        "hotel": _spec({"area": "east"}, ["phone"]),
    })
    user, act = user_for(world_db, goal)
    assert list(act) == ["Restaurant-Inform"]
    assert slots(act, "Restaurant-Inform") == {"Food": "thai", "Area": "centre"}
    assert not user.done and not user.complete and user.turn == 2


def test_initiative_pops_at_most_four_items(world_db):
    info = {"area": "east", "stars": "4", "parking": "yes", "internet": "yes", "type": "hotel",
            "pricerange": "cheap"}
    user, first = user_for(world_db, hotel_goal(info=info))
    second = user.respond(REQMORE)
    assert len(first["Hotel-Inform"]) == 4 and len(second["Hotel-Inform"]) == 2
    given = {**slots(first, "Hotel-Inform"), **slots(second, "Hotel-Inform")}
    assert given == {"Area": "east", "Stars": "4", "Parking": "yes", "Internet": "yes",
                     "Type": "hotel", "Price": "cheap"}


def test_info_then_requests_then_booking_slots(world_db):
    goal = hotel_goal(book={"people": "2", "day": "monday", "stay": "3"})
    user, act = user_for(world_db, goal)
    assert set(slots(act, "Hotel-Inform")) == {"Area", "Stars"}
    act = user.respond(REQMORE)  # informs done -> next_domain_incomplete pushes the requests
    assert slots(act, "Hotel-Request") == {"Phone": "?", "Post": "?"}
    act = user.respond({"Hotel-Inform": [["Phone", "0122"], ["Post", "cb11aa"]]})
    # all three booking slots in one turn (booking informs pop up to 10)
    assert slots(act, "Hotel-Inform") == {"People": "2", "Day": "monday", "Stay": "3"}
    assert not user.complete


def test_pop_limited_to_items_pushed_this_turn(world_db):
    info = {"area": "east", "stars": "4", "parking": "yes", "internet": "yes", "type": "hotel"}
    user, act = user_for(world_db, hotel_goal(info=info), seed=3)
    given = set(slots(act, "Hotel-Inform"))
    wrong_slot = sorted(given)[0]
    full = {"Area": "area", "Stars": "stars", "Parking": "parking", "Internet": "internet",
            "Type": "type"}[wrong_slot]
    act = user.respond({"Hotel-Inform": [[wrong_slot, "zzz"]]})
    # one correction was pushed, so exactly one item is popped although more informs wait
    assert act == {"Hotel-Inform": [[wrong_slot, info[full]]]}


def test_request_name_stops_the_pop(world_db):
    goal = Goal(["attraction"], {"attraction": _spec({"area": "west"}, ["name", "phone"])})
    user, _ = user_for(world_db, goal)
    act = user.respond(REQMORE)
    assert act == {"Attraction-Request": [["Name", "?"]]}  # name alone first


# --- reactions, one per system intent ---------------------------------------------------------

def test_inform_of_requested_slots_completes(world_db):
    user, _ = user_for(world_db, hotel_goal())
    user.respond(REQMORE)
    act = user.respond({"Hotel-Inform": [["Phone", "01223"], ["Post", "cb11aa"]]})
    assert user.complete and user.done and act == BYE


def test_requested_value_ignored_while_informs_pending(world_db):
    info = {"area": "east", "stars": "4", "parking": "yes", "internet": "yes", "type": "hotel"}
    user, _ = user_for(world_db, hotel_goal(info=info))
    user.respond({"Hotel-Inform": [["Phone", "01223"], ["Post", "cb11aa"]]})
    assert not user.complete  # one inform was still pending when the answer came


def test_inform_contradicting_constraint_is_corrected(world_db):
    user, _ = user_for(world_db, hotel_goal())
    act = user.respond({"Hotel-Inform": [["Area", "west"], ["Name", "x"]]})
    assert act == {"Hotel-Inform": [["Area", "east"]]}


def test_time_constraints_are_directional(world_db):
    goal = Goal(["train"], {"train": _spec(
        {"departure": "cambridge", "destination": "ely", "day": "monday", "arriveBy": "10:00"},
        ["price"])})
    user, _ = user_for(world_db, goal)
    user.respond(REQMORE)
    act = user.respond({"Train-Inform": [["Arrive", "09:30"]]})   # earlier arrival is fine
    assert "Train-Inform" not in act
    act = user.respond({"Train-Inform": [["Arrive", "10:30"]]})   # later arrival is wrong
    assert act == {"Train-Inform": [["Arrive", "10:00"]]}
    goal.spec["train"]["info"] = {"departure": "cambridge", "destination": "ely",
                                  "day": "monday", "leaveAt": "10:00"}
    user, _ = user_for(world_db, goal)
    user.respond(REQMORE)
    assert "Train-Inform" not in user.respond({"Train-Inform": [["Leave", "10:30"]]})
    assert user.respond({"Train-Inform": [["Leave", "09:30"]]}) == {
        "Train-Inform": [["Leave", "10:00"]]}


def test_recommend_works_like_inform(world_db):
    user, _ = user_for(world_db, hotel_goal())
    assert user.respond({"Hotel-Recommend": [["Stars", "2"]]}) == {"Hotel-Inform": [["Stars", "4"]]}
    user.respond(REQMORE)
    user.respond({"Hotel-Recommend": [["Phone", "1"], ["Post", "2"]]})
    assert user.complete


def test_request_answered_from_goal_or_dontcare(world_db):
    goal = hotel_goal(book={"people": "2", "day": "monday", "stay": "3"})
    user, _ = user_for(world_db, goal, dontcare_p=1.0)
    assert user.respond({"Hotel-Request": [["Area", "?"]]}) == {"Hotel-Inform": [["Area", "east"]]}
    assert user.respond({"Booking-Request": [["People", "?"]]}) == {
        "Hotel-Inform": [["People", "2"]]}
    assert user.respond({"Hotel-Request": [["Price", "?"]]}) == {
        "Hotel-Inform": [["Price", "dontcare"]]}
    user, _ = user_for(world_db, goal, dontcare_p=0.0)
    act = user.respond({"Hotel-Request": [["Price", "?"]]})  # nothing to say: next requests
    assert "Price" not in slots(act, "Hotel-Inform")


def test_request_of_requested_slot_is_not_answered(world_db):
    user, _ = user_for(world_db, hotel_goal(), dontcare_p=1.0)
    act = user.respond({"Hotel-Request": [["Phone", "?"]]})
    assert "Hotel-Inform" not in act


def test_select_states_own_value_or_picks_an_option(world_db):
    user, _ = user_for(world_db, hotel_goal())
    act = user.respond({"Hotel-Select": [["Area", "west"], ["Area", "east"], ["Choice", "2"]]})
    assert act == {"Hotel-Inform": [["Area", "east"]]}
    user.respond(REQMORE)
    act = user.respond({"Hotel-Select": [["Type", "hotel"], ["Type", "guesthouse"]]})
    assert slots(act, "Hotel-Inform")["Type"] in ("hotel", "guesthouse")


def test_nooffer_with_fail_info_switches_to_real_info(world_db):
    goal = hotel_goal(info={"area": "east", "stars": "4"}, fail_info={"area": "west", "stars": "4"})
    user, act = user_for(world_db, goal)
    assert slots(act, "Hotel-Inform")["Area"] == "west"
    act = user.respond({"Hotel-NoOffer": [["Area", "west"], ["Stars", "4"]]})
    assert act == {"Hotel-Inform": [["Area", "east"]]}
    # a second NoOffer has no alternative left: the user gives up
    act = user.respond({"Hotel-NoOffer": [["Area", "east"]]})
    assert act == BYE and user.done and not user.complete


def test_nooffer_without_fail_info_gives_up(world_db):
    user, _ = user_for(world_db, hotel_goal())
    assert user.respond({"Hotel-NoOffer": [["Area", "east"]]}) == BYE
    assert user.done and not user.complete


def test_slotless_nooffer_is_invisible(world_db):
    user, _ = user_for(world_db, hotel_goal())
    user.respond({"Hotel-NoOffer": [["none", "none"]]})
    assert not user.done


def test_nobook_with_and_without_fail_book(world_db):
    book = {"people": "2", "day": "monday", "stay": "3"}
    goal = hotel_goal(reqt=[], book=book, fail_book={**book, "stay": "4"})
    user, _ = user_for(world_db, goal)
    act = user.respond(REQMORE)
    assert slots(act, "Hotel-Inform")["Stay"] == "4"
    act = user.respond({"Booking-NoBook": [["Stay", "4"]]})
    assert act == {"Hotel-Inform": [["Stay", "3"]]}
    assert user.respond({"Booking-NoBook": [["Stay", "3"]]}) == BYE
    assert user.done and not user.complete
    user, _ = user_for(world_db, hotel_goal(reqt=[], book=book))
    user.respond(REQMORE)
    assert user.respond({"Booking-NoBook": [["Day", "monday"]]}) == BYE


def test_booking_book_with_ref_completes(world_db):
    goal = hotel_goal(reqt=[], book={"people": "2", "day": "monday", "stay": "3"})
    user, _ = user_for(world_db, goal)
    user.respond(REQMORE)  # the user informs the booking slots; cur_domain = hotel
    act = user.respond({"Booking-Book": [["Ref", "00000001"]]})
    assert user.complete and user.done and act == BYE


def test_booking_needs_ref_and_right_values(world_db):
    goal = hotel_goal(reqt=[], book={"people": "2", "day": "monday", "stay": "3"})
    user, _ = user_for(world_db, goal)
    user.respond(REQMORE)
    user.respond({"Booking-Book": [["People", "2"]]})
    assert not user.complete
    act = user.respond({"Booking-Book": [["Ref", "00000001"], ["Day", "friday"]]})
    assert not user.complete and act == {"Hotel-Inform": [["Day", "monday"]]}


def test_booking_without_goal_domain_in_focus_is_ignored(world_db):
    goal = hotel_goal(reqt=[], book={"people": "2", "day": "monday", "stay": "3"})
    user, _ = user_for(world_db, goal)
    user.respond({"Restaurant-Inform": [["Food", "thai"]]})  # system moves cur_domain away
    user.respond({"Booking-Book": [["Ref", "00000001"]], "Restaurant-Inform": [["Name", "x"]]})
    assert not user.complete


def test_offerbooked_completes_train_and_offerbook_does_not(world_db):
    goal = Goal(["train"], {"train": _spec(
        {"departure": "cambridge", "destination": "ely", "day": "monday", "leaveAt": "10:00"},
        book={"people": "3"})})
    user, _ = user_for(world_db, goal)
    user.respond(REQMORE)
    user.respond({"Train-OfferBook": [["Ref", "00000007"]]})
    assert not user.complete
    assert user.respond({"Train-OfferBooked": [["Ref", "00000007"], ["Id", "tr1"]]}) == BYE
    assert user.complete


def test_thank_after_a_booking_when_more_domains_wait(world_db):
    goal = Goal(["restaurant", "attraction"], {
        "restaurant": _spec({"food": "thai"}, book={"people": "2", "day": "monday",
                                                    "time": "18:00"}),
        "attraction": _spec({"area": "west"}, ["phone"]),
    })
    user, _ = user_for(world_db, goal)
    assert set(slots(user.respond(REQMORE), "Restaurant-Inform")) == {"People", "Day", "Time"}
    assert user.respond({"Booking-Book": [["Ref", "00000002"]]}) == {
        "general-thank": [["none", "none"]]}
    assert user.respond(REQMORE) == {"Attraction-Inform": [["Area", "west"]]}


def test_general_acts_change_nothing(world_db):
    user, _ = user_for(world_db, hotel_goal())
    act = user.respond({"general-bye": [["none", "none"]], "general-welcome": [["none", "none"]]})
    assert act == {"Hotel-Request": [["Phone", "?"], ["Post", "?"]]}
    assert not user.done


def test_taxi_route_from_place_address(world_db):
    goal = Goal(["hotel", "taxi"], {
        "hotel": _spec({"area": "east"}, ["address"]),
        "taxi": _spec({"leaveAt": "10:00"}, ["car type", "phone"]),
    })
    user, _ = user_for(world_db, goal, dontcare_p=0.0)
    user.respond(REQMORE)
    user.respond({"Hotel-Inform": [["Addr", "2 east road"]]})
    act = user.respond({"Taxi-Request": [["Dest", "?"], ["Depart", "?"]]})
    assert act == {"Taxi-Inform": [["Dest", "2 east road"]]}


# --- ending, malformed input, determinism -------------------------------------------------------

def test_turn_cap_is_twenty_system_actions(world_db):
    user, _ = user_for(world_db, hotel_goal())
    n = 0
    while not user.done:
        act = user.respond(REQMORE)
        n += 1
    assert n == 20 and act == BYE and not user.complete


def test_turn_cap_follows_max_turn(world_db):
    user, _ = user_for(world_db, hotel_goal(), max_turn=10)
    n = 0
    while not user.done:
        user.respond(REQMORE)
        n += 1
    assert n == 5


def test_respond_after_done_raises(world_db):
    user, _ = user_for(world_db, hotel_goal())
    user.respond({"Hotel-NoOffer": [["Area", "east"]]})
    with pytest.raises(DpwaError):
        user.respond(REQMORE)


def test_malformed_parts_are_counted_and_ignored(world_db):
    user, _ = user_for(world_db, hotel_goal())
    act = user.respond({
        "Spaceship-Inform": [["Area", "x"]],         # unknown domain
        "Hotel-Dance": [["Area", "x"]],              # unknown intent
        "Hotel-Inform": [["Colour", "red"], ["Area", "west"], ["Stars"]],  # bad slot, bad pair
        "general-hooray": [["none", "none"]],
    })
    assert user.malformed == 5
    assert act == {"Hotel-Inform": [["Area", "east"]]}  # the valid part still counts
    user.respond("not an act")  # type: ignore[arg-type]
    assert user.malformed == 6 and not user.done


def test_empty_goal_rejected(world_db):
    with pytest.raises(DpwaError):
        AgendaUser(world_db).reset(Goal([], {}), random.Random(0))


def test_same_seed_same_dialogue(world_db):
    info = {"area": "east", "stars": "4", "parking": "yes", "internet": "yes", "type": "hotel"}
    goal = hotel_goal(info=info)
    system = [{"Hotel-Request": [["Price", "?"]]}, REQMORE,
              {"Hotel-Select": [["Name", "a"], ["Name", "b"]]}, REQMORE]

    def dialogue(seed):
        user, act = user_for(world_db, goal, seed=seed)
        return [act] + [user.respond(s) for s in system]

    assert dialogue(5) == dialogue(5)
    assert len({repr(dialogue(s)) for s in range(10)}) > 1


def test_goal_is_not_mutated(world_db):
    goal = hotel_goal(fail_info={"area": "west", "stars": "4"})
    before = repr(goal)
    user, _ = user_for(world_db, goal)
    user.respond({"Hotel-NoOffer": [["Area", "west"]]})
    user.respond({"Hotel-Inform": [["Phone", "1"], ["Post", "2"]]})
    assert repr(goal) == before
