"""Tracker in both worlds: ConvLab-2's ``Choice=any``, ``NotBook`` and "the same ..." user acts,
and hospital/police acts, on the tiny world's DB (conftest ``world_db``/``world_dst``)."""

from __future__ import annotations

from dpwa_cli.multiwoz.dst import (
    copy_state,
    is_same_reference,
    resolve_same,
)
from dpwa_cli.multiwoz.state import active_indices
from tests.helpers import NONE


def track(dst, *user_acts):
    state = dst.init_state()
    for act in user_acts:
        dst.update_user(state, act)
    return state


def test_choice_any_is_recorded_per_domain_and_changes_no_belief(world_dst, world_db):
    before = track(world_dst, {"Hotel-Inform": [["Area", "east"]]})
    state = track(world_dst, {"Hotel-Inform": [["Area", "east"]]},
                  {"Hotel-Inform": [["Choice", "any"]]})
    assert state.choice_any == {"hotel"} and state.cur_domain == "hotel"
    assert state.belief == before.belief
    assert "choice" not in state.belief["hotel"]["semi"]
    world_dst.update_user(state, {"Train-Inform": [["Choice", "any"], ["Day", "friday"]]})
    assert state.choice_any == {"hotel", "train"}
    assert state.belief["train"]["semi"]["day"] == "friday"
    # not part of the 392 bits: the same state without the flag encodes identically
    plain = copy_state(state)
    plain.choice_any.clear()
    assert active_indices(state, world_db) == active_indices(plain, world_db)


def test_notbook_is_recorded_and_books_nothing(world_dst):
    state = track(world_dst, {"Restaurant-Inform": [["Food", "italian"]]},
                  {"Restaurant-Inform": [["NotBook", "none"]]})
    assert state.notbook == {"restaurant"}
    assert state.booked == {}
    book = state.belief["restaurant"]["book"]
    assert book["booked"] == [] and all(book[k] == "" for k in ("people", "day", "time"))


def test_the_same_people_and_day_resolve_to_the_other_domains_values(world_dst):
    state = track(world_dst, {"Hotel-Inform": [["People", "2"], ["Day", "friday"], ["Stay", "3"]]},
                  {"Restaurant-Inform": [["People", "the same"], ["Day", "the same day"],
                                         ["Time", "19:00"]]})
    book = state.belief["restaurant"]["book"]
    assert (book["people"], book["day"], book["time"]) == ("2", "friday", "19:00")
    world_dst.update_user(state, {"Train-Inform": [["Day", "the same day"],
                                                   ["People", "The same"]]})
    assert state.belief["train"]["semi"]["day"] == "friday"  # train day is a semi slot
    assert state.belief["train"]["book"]["people"] == "2"


def test_the_same_with_a_named_domain_prefers_that_domain(world_dst):
    state = track(world_dst, {"Hotel-Inform": [["Area", "east"], ["Price", "moderate"]]},
                  {"Attraction-Inform": [["Area", "west"]]})
    same_as_hotel = [["Area", "same area as the hotel"],
                     ["Price", "in the same price range as the hotel"]]
    world_dst.update_user(state, {"Restaurant-Inform": same_as_hotel})
    semi = state.belief["restaurant"]["semi"]
    assert (semi["area"], semi["pricerange"]) == ("east", "moderate")
    # no domain named: the domain the user informed most recently (the restaurant is itself)
    state = track(world_dst, {"Hotel-Inform": [["Area", "east"]]},
                  {"Attraction-Inform": [["Area", "west"]]},
                  {"Restaurant-Inform": [["Area", "the same area"]]})
    assert state.belief["restaurant"]["semi"]["area"] == "west"
    assert state.recent == ["hotel", "attraction", "restaurant"]


def test_unresolvable_same_keeps_the_belief_and_real_values_are_not_references(world_dst):
    state = track(world_dst, {"Restaurant-Inform": [["Day", "the same day"], ["Food", "chinese"]]})
    assert state.belief["restaurant"]["book"]["day"] == ""
    assert state.belief["restaurant"]["semi"]["food"] == "chinese"
    assert resolve_same(state, "restaurant", "day", "the same day") is None
    state = track(world_dst, {"Restaurant-Inform": [["Name", "sesame restaurant and bar"]]})
    assert state.belief["restaurant"]["semi"]["name"] == "sesame restaurant and bar"
    assert not is_same_reference("sesame restaurant and bar")
    assert all(is_same_reference(v) for v in (
        "the same", "the same day", "in the same price range as the hotel",
        "same area as the restaurant", "The Same"))


def test_copy_state_copies_the_world_fields(world_dst):
    state = track(world_dst, {"Hotel-Inform": [["Area", "east"], ["Choice", "any"]]},
                  {"Restaurant-Inform": [["NotBook", "none"]]})
    copy = copy_state(state)
    assert (copy.choice_any, copy.notbook, copy.recent) == ({"hotel"}, {"restaurant"}, ["hotel"])
    copy.choice_any.add("train")
    copy.notbook.add("hotel")
    copy.recent.append("train")
    assert (state.choice_any, state.notbook, state.recent) == ({"hotel"}, {"restaurant"},
                                                               ["hotel"])


def test_hospital_and_police_acts_are_tracked(world_dst):
    state = track(world_dst, {"Hospital-Inform": NONE + [["Department", "Neurology"]]})
    assert state.belief["hospital"]["semi"]["department"] == "neurology"
    assert state.cur_domain == "hospital"
    world_dst.update_user(state, {"Hospital-Request": [["Phone", "?"], ["Addr", "?"],
                                                       ["Post", "?"]]})
    assert state.request["hospital"] == {"phone", "address", "postcode"}
    world_dst.update_user(state, {"Police-Inform": NONE})
    assert state.cur_domain == "police"
    world_dst.update_user(state, {"Police-Request": [["Addr", "?"], ["Phone", "?"]]})
    assert state.request["police"] == {"address", "phone"}
    assert state.belief["police"]["book"]["booked"] == []
