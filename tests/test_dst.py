"""RuleDST and ValueNormalizer: reactions to user and system acts, value normalisation."""

from __future__ import annotations

import json
import zipfile
from collections import Counter
from pathlib import Path

import pytest

from dpwa_cli.multiwoz.db import Database
from dpwa_cli.multiwoz.dst import (
    DialogueState,
    RuleDST,
    ValueNormalizer,
    act_key,
    copy_state,
    normalize_time,
)
from dpwa_cli.multiwoz.ontology import BELIEF, DONTCARE, NOT_MENTIONED

# Not the tiny world's DB (tests/fixtures/tiny_world.py): MultiWOZ's awkward values ("the ...",
# "'s", "guest house", "swimmingpool", "centre" inside a name) for the normaliser to match; as
# rows of the shared world they would change its DB-count bits in every session and agent test.
TABLES = {
    "restaurant": [
        {"name": "the copper kettle", "area": "centre", "food": "british", "pricerange": "cheap"},
        {"name": "nandos city centre", "area": "centre", "food": "portuguese",
         "pricerange": "cheap"},
        {"name": "curry garden", "area": "east", "food": "indian", "pricerange": "expensive"},
    ],
    "hotel": [
        {"name": "a and b guest house", "area": "east", "parking": "yes", "type": "guesthouse",
         "stars": "4", "internet": "yes", "pricerange": "moderate"},
        {"name": "rosa's bed and breakfast", "area": "south", "parking": "yes",
         "type": "guesthouse", "stars": "4", "internet": "yes", "pricerange": "cheap"},
    ],
    "attraction": [
        {"name": "the cambridge punter", "area": "centre", "type": "boat",
         "entrance fee": "?"},
        {"name": "kettle's yard", "area": "west", "type": "museum", "entrance fee": "free"},
        {"name": "abbey pool", "area": "east", "type": "swimmingpool", "entrance fee": "?"},
    ],
    "hospital": [{"department": "cardiology"}],
    "police": [{"name": "parkside police station"}],
    "train": [
        {"trainID": "TR7075", "day": "monday", "departure": "cambridge",
         "destination": "london kings cross", "leaveAt": "05:00", "arriveBy": "05:51"},
    ],
}


@pytest.fixture(scope="module")
def db() -> Database:
    return Database(TABLES, {"taxi_colors": ["black"], "taxi_types": ["toyota"]})


@pytest.fixture(scope="module")
def norm(db: Database) -> ValueNormalizer:
    return ValueNormalizer.from_database(db)


@pytest.fixture()
def dst(norm: ValueNormalizer, db: Database) -> RuleDST:
    return RuleDST(norm, db)


def test_init_state_shape(dst: RuleDST) -> None:
    st = dst.init_state()
    assert set(st.belief) == set(BELIEF)
    for domain, (book_keys, semi_keys) in BELIEF.items():
        assert list(st.belief[domain]["book"]) == list(book_keys)
        assert list(st.belief[domain]["semi"]) == list(semi_keys)
        assert st.belief[domain]["book"]["booked"] == []
        assert all(v == "" for v in st.belief[domain]["semi"].values())
    assert st.request == {} and st.user_act == {} and st.repeat == 0
    assert st.cur_domain is None and st.booked == {}
    # Fresh states do not share mutable parts.
    other = dst.init_state()
    other.belief["hotel"]["semi"]["area"] = "east"
    assert st.belief["hotel"]["semi"]["area"] == ""


def test_inform_semi_book_trainid(dst: RuleDST) -> None:
    st = dst.init_state()
    dst.update_user(st, {"Hotel-Inform": [["Area", "East "], ["Stars", "4"], ["Stay", " 3 "],
                                          ["Day", "Friday"], ["Choice", "2"], ["none", "none"]],
                         "Train-Inform": [["Id", "TR7075"], ["People", "2"],
                                          ["Depart", "Cambridge"]],
                         "Taxi-Inform": [["Depart", "Kettle's Yard"], ["Leave", "1545"]]})
    hotel = st.belief["hotel"]
    assert hotel["semi"]["area"] == "east" and hotel["semi"]["stars"] == "4"
    assert hotel["book"]["stay"] == "3" and hotel["book"]["day"] == "friday"
    assert "choice" not in hotel["semi"] and "choice" not in hotel["book"]
    train = st.belief["train"]
    assert train["book"]["trainID"] == "tr7075" and train["book"]["people"] == "2"
    assert train["semi"]["departure"] == "cambridge"
    # Taxi departure/destination are book keys (raw), leaveAt is semi (normalised).
    assert st.belief["taxi"]["book"]["departure"] == "kettle's yard"
    assert st.belief["taxi"]["semi"]["leaveAt"] == "15:45"
    assert st.cur_domain == "taxi"   # the last real domain of the act


def test_request_accumulates(dst: RuleDST) -> None:
    st = dst.init_state()
    dst.update_user(st, {"Hotel-Request": [["Phone", "?"], ["Post", "?"]]})
    dst.update_user(st, {"Hotel-Inform": [["Area", "east"]]})
    dst.update_user(st, {"Hotel-Request": [["Ref", "?"], ["none", "?"]],
                         "Train-Request": [["Ticket", "?"], ["Time", "?"]]})
    assert st.request == {"hotel": {"phone", "postcode", "Ref"},
                          "train": {"price", "duration"}}


def test_general_and_booking_skipped(dst: RuleDST) -> None:
    st = dst.init_state()
    act = {"general-thank": [["none", "none"]], "Booking-Inform": [["People", "4"]]}
    dst.update_user(st, act)
    assert st.user_act is act
    assert st.belief == dst.init_state().belief and st.request == {}
    assert st.cur_domain is None


def test_repeat_counter(dst: RuleDST) -> None:
    st = dst.init_state()
    a = {"Hotel-Inform": [["Area", "east"], ["Stars", "4"]], "general-thank": [["none", "none"]]}
    same = {"general-thank": [["none", "none"]], "Hotel-Inform": [["Stars", "4"], ["Area", "east"]]}
    other = {"Hotel-Inform": [["Area", "west"], ["Stars", "4"]]}
    counts = []
    for act in (a, a, same, same, other, other, a):
        dst.update_user(st, act)
        counts.append(st.repeat)
    assert counts == [0, 1, 2, 3, 0, 1, 0]
    dst.update_user(st, a)
    assert st.repeat == 1
    assert act_key(a) == act_key(same) != act_key(other)


def test_system_updates_cur_domain(dst: RuleDST) -> None:
    st = dst.init_state()
    dst.update_user(st, {"Hotel-Inform": [["Area", "east"]]})
    dst.update_system(st, {"Restaurant-Inform": [["Name", "curry garden"]],
                           "general-reqmore": [["none", "none"]]})
    assert st.cur_domain == "restaurant"
    dst.update_system(st, {"general-bye": [["none", "none"]]})
    assert st.cur_domain == "restaurant"
    assert st.booked == {}


def test_update_system_bookings(dst: RuleDST) -> None:
    st = dst.init_state()
    dst.update_user(st, {"Restaurant-Inform": [["Food", "indian"]]})
    dst.update_system(st, {"Booking-Book": [["Ref", "00000002"], ["Name", "curry garden"]]})
    assert st.booked == {"restaurant": 2}
    assert st.belief["restaurant"]["book"]["booked"] == [{"reference": "00000002", "row": 2}]
    # Free-text refs (human data) mark the domain booked with row -1.
    dst.update_system(st, {"Train-OfferBooked": [["Ref", "BMUKPTG6"], ["Ticket", "10 pounds"]]})
    assert st.booked == {"restaurant": 2, "train": -1}
    assert st.cur_domain == "train"
    # An 8-digit ref past the DB's size is not a row.
    dst.update_system(st, {"Booking-Book": [["Ref", "00000001"]], "Hotel-Inform": [["none", ""]]})
    assert st.booked["hotel"] == 1
    dst.update_system(st, {"Hotel-Inform": [["Ref", "00000099"]]})
    assert st.booked["hotel"] == -1


def test_update_system_non_bookings(dst: RuleDST) -> None:
    st = dst.init_state()
    dst.update_system(st, {"Booking-Book": [["Ref", "00000001"]]})   # no current domain
    assert st.booked == {}
    dst.update_user(st, {"Hotel-Inform": [["Area", "east"]]})
    for act in ({"Booking-Request": [["Ref", "?"]]}, {"Booking-NoBook": [["Ref", "00000001"]]},
                {"Booking-Book": [["Ref", "none"]]}, {"Booking-Inform": [["Day", "monday"]]},
                {"Hotel-NoOffer": [["Ref", "00000001"]]}):
        dst.update_system(st, act)
    assert st.booked == {}
    dst.update_system(st, {"Booking-Inform": [["Ref", "00000000"]]})
    assert st.booked == {"hotel": 0}


def test_copy_state_is_independent(dst: RuleDST) -> None:
    st = dst.init_state()
    dst.update_user(st, {"Hotel-Inform": [["Area", "east"]], "Hotel-Request": [["Phone", "?"]]})
    dst.update_system(st, {"Booking-Book": [["Ref", "00000000"]]})
    cp = copy_state(st)
    assert cp == st and isinstance(cp, DialogueState)
    dst.update_user(cp, {"Hotel-Inform": [["Area", "west"], ["Day", "monday"]],
                         "Hotel-Request": [["Post", "?"]]})
    dst.update_system(cp, {"Booking-Book": [["Ref", "00000001"]]})
    assert st.belief["hotel"]["semi"]["area"] == "east" and st.belief["hotel"]["book"]["day"] == ""
    assert st.request == {"hotel": {"phone"}} and st.booked == {"hotel": 0}
    assert st.belief["hotel"]["book"]["booked"][0]["row"] == 0


def test_normalizer_db_values(norm: ValueNormalizer) -> None:
    n = norm.normalize
    assert n("restaurant", "area", "Centre") == "centre"
    assert n("restaurant", "area", "center") == "centre"
    assert n("attraction", "name", "cambridge punter") == "the cambridge punter"
    assert n("attraction", "name", "The Cambridge  Punter") == "the cambridge punter"
    assert n("restaurant", "name", "copper kettle") == "the copper kettle"
    assert n("attraction", "name", "kettle 's yard") == "kettle's yard"
    assert n("hotel", "name", "rosas bed and breakfast") == "rosa's bed and breakfast"
    assert n("hotel", "name", "a and b guesthouse") == "a and b guest house"     # edit distance
    assert n("restaurant", "name", "nandos city center") == "nandos city centre"
    assert n("attraction", "type", "swimming pool") == "swimmingpool"
    assert n("hotel", "type", "Guesthouse") == "guesthouse"
    # Short values get no fuzzy matching; unknown values stay lower-cased and space-squeezed.
    assert n("attraction", "type", "boats") == "boats"
    assert n("restaurant", "food", "  Modern   Thai ") == "modern thai"
    assert n("hotel", "area", "dont care") == "dontcare"
    assert n("hotel", "area", "Don't Care") == "dontcare"
    assert n("train", "trainID", "TR7075") == "tr7075"
    assert n("hotel", "parking", "free") == "yes" and n("hotel", "internet", "Free") == "yes"
    # Cached results are identical.
    assert n("restaurant", "area", "center") == "centre"


def test_normalizer_times(norm: ValueNormalizer) -> None:
    n = norm.normalize
    for raw, want in [("15:45", "15:45"), ("1545", "15:45"), ("15.45", "15:45"),
                      ("3:45 pm", "15:45"), ("3:45pm", "15:45"), ("9:30", "09:30"),
                      ("930", "09:30"), ("3 pm", "15:00"), ("12 am", "00:00"),
                      ("after 17:00", "17:00"), ("24:30", "24:30")]:
        assert n("train", "leaveAt", raw) == want, raw
    assert n("taxi", "arriveBy", "sometime soon") == "sometime soon"
    assert n("train", "arriveBy", "13:45 pm") == "13:45 pm"       # not safely parseable
    assert normalize_time("25:00") is None and normalize_time("noon") is None


def test_normalizer_extra_values(db: Database) -> None:
    norm = ValueNormalizer.from_database(db, extra={"hotel": {"name": ["Alpha-Milton Lodge"]}})
    assert norm.normalize("hotel", "name", "alpha - milton lodge") == "alpha-milton lodge"
    assert norm.normalize("hotel", "name", "a and b guest house") == "a and b guest house"


def _canon(v: str) -> str:
    v = " ".join(str(v).lower().split())
    return "" if v in NOT_MENTIONED else "dontcare" if v in DONTCARE else v


@pytest.mark.mirror
@pytest.mark.slow
def test_val_agreement_with_annotation(mirror_dir: Path) -> None:
    """Replays val user acts; prints slot/joint agreement with ``metadata`` (no assertion)."""
    db = Database.load(mirror_dir / "db")
    norm = ValueNormalizer.from_database(db)
    dst = RuleDST(norm, db)
    with zipfile.ZipFile(mirror_dir / "val.json.zip") as z:
        dialogues = json.loads(z.read(z.namelist()[0]))
    stats: Counter = Counter()
    for dialogue in dialogues.values():
        st = dst.init_state()
        log = dialogue["log"]
        for t in range(0, len(log) - 1, 2):
            if t:
                dst.update_system(st, log[t - 1]["dialog_act"])
            dst.update_user(st, log[t]["dialog_act"])
            meta = log[t + 1]["metadata"]
            joint = joint_norm = True
            for domain, (_, semi) in BELIEF.items():
                annotated = meta.get(domain, {}).get("semi", {})
                for slot in semi:
                    if slot not in annotated:
                        continue
                    ours = _canon(st.belief[domain]["semi"][slot])
                    theirs = _canon(annotated[slot])
                    theirs_n = _canon(norm.normalize(domain, slot, theirs)) if theirs else ""
                    stats["slots"] += 1
                    stats["raw"] += ours == theirs
                    stats["norm"] += ours == theirs_n
                    if ours or theirs_n:
                        stats["filled"] += 1
                        stats["filled_ok"] += ours == theirs_n
                    joint &= ours == theirs
                    joint_norm &= ours == theirs_n
            stats["turns"] += 1
            stats["joint"] += joint
            stats["joint_norm"] += joint_norm
    assert stats["turns"] > 7000
    print(f"\nval DST vs metadata over {stats['turns']} system turns, {stats['slots']} slots: "
          f"slot {stats['raw'] / stats['slots']:.4f} (both normalised "
          f"{stats['norm'] / stats['slots']:.4f}; on slots filled on either side "
          f"{stats['filled_ok'] / stats['filled']:.4f}), "
          f"joint {stats['joint'] / stats['turns']:.4f} (normalised {stats['joint_norm'] / stats['turns']:.4f})")
