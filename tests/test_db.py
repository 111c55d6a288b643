"""Database: constraint semantics, indexes, taxi, load errors (tiny hand-made DB)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.db import Database, booking_ref, parse_time
from dpwa_cli.multiwoz.ontology import DOMAINS
from tests.fixtures.tiny_world import write_db

TABLES: dict[str, object] = {
    "restaurant": [
        {"name": "Pizza Place", "area": "Centre", "food": "italian", "pricerange": "cheap",
         "location": [52.2, 0.1], "phone": None},
        {"name": "curry house", "area": "east", "food": "indian", "pricerange": "moderate",
         "location": [52.2, 0.1], "phone": "01223000001"},
        {"name": "the golden wok", "area": "centre ", "food": "chinese",
         "pricerange": "cheap", "location": [52.2, 0.1], "phone": "01223000002"},
    ],
    "hotel": [
        {"name": "a house", "area": "north", "parking": "yes", "stars": "4",
         "price": {"single": "50"}, "type": "guesthouse"},
        {"name": "b hotel", "area": "north", "parking": "no", "stars": "3",
         "price": {"single": "90"}, "type": "hotel", "n": "yes"},
    ],
    "attraction": [{"name": "museum one", "area": "west", "type": "museum",
                    "entrance fee": "free"}],
    "hospital": [{"department": "cardiology", "id": 0, "phone": "01223000003"}],
    "police": [{"name": "Parkside Police Station", "id": 0, "phone": "01223358966"}],
    "taxi": {"taxi_colors": ["black", "white"], "taxi_types": ["toyota", "skoda"],
             "taxi_phone": ["^[0-9]{10}$"]},
    "train": [
        {"trainID": "TR0001", "day": "monday", "departure": "cambridge",
         "destination": "ely", "leaveAt": "05:00", "arriveBy": "05:20"},
        {"trainID": "TR0002", "day": "monday", "departure": "ely",
         "destination": "cambridge", "leaveAt": "09:30", "arriveBy": "09:50"},
        {"trainID": "TR0003", "day": "monday", "departure": "cambridge",
         "destination": "ely", "leaveAt": "17:45", "arriveBy": "18:05"},
        {"trainID": "TR0004", "day": "friday", "departure": "cambridge",
         "destination": "ely", "leaveAt": "9:30", "arriveBy": "?"},
    ],
}
TABLES_WITHOUT_TAXI = {k: v for k, v in TABLES.items() if k != "taxi"}


@pytest.fixture()
def db(tmp_path: Path) -> Database:
    return Database.load(write_db(tmp_path / "db", TABLES))


def test_sizes_and_booking_ref(db: Database) -> None:
    assert [db.size(d) for d in DOMAINS] == [1, 1, 2, 1, 3, 1, 4]
    assert booking_ref(5) == "00000005"
    assert booking_ref(12345678) == "12345678"


def test_exact_match_is_case_insensitive_and_stripped(db: Database) -> None:
    assert db.query("restaurant", {"area": "centre"}) == [0, 2]
    assert db.query("restaurant", {"area": " CENTRE "}) == [0, 2]
    assert db.query("restaurant", {"name": "pizza place"}) == [0]
    assert db.count("restaurant", {"area": "centre", "pricerange": "cheap", "food": "Chinese"}) == 1
    assert db.count("restaurant", {"area": "south"}) == 0
    assert db.count("police", {"name": "parkside police station"}) == 1


def test_ignored_values_and_slots(db: Database) -> None:
    for v in ("", "not mentioned", "dontcare", "dont care", "don't care", "do n't care",
              "Dont Care"):
        assert db.count("restaurant", {"area": v}) == 3
    # A slot the domain's records lack is ignored.
    assert db.count("restaurant", {"stars": "5"}) == 3
    # Non-string fields are not indexed: hotel price dicts, location lists, int ids.
    assert db.count("hotel", {"price": "cheap"}) == 2
    assert db.count("hospital", {"id": "7"}) == 1
    # Records lacking a slot (or holding None there) pass a constraint on it.
    assert db.query("hotel", {"n": "no"}) == [0]
    assert db.query("restaurant", {"phone": "01223000002"}) == [0, 2]


def test_time_constraints(db: Database) -> None:
    assert db.query("train", {"leaveAt": "09:30"}) == [1, 2, 3]      # record >= constraint
    assert db.query("train", {"leaveAt": "09:31"}) == [2]
    assert db.query("train", {"leaveAt": "9:30"}) == [1, 2, 3]
    assert db.query("train", {"arriveBy": "09:50"}) == [0, 1, 3]     # record <= constraint;
    assert db.query("train", {"arriveBy": "09:49"}) == [0, 3]        # "?" record time passes
    assert db.query("train", {"arriveBy": "00:00"}) == [3]
    # Unparsable constraint times are ignored.
    assert db.count("train", {"leaveAt": "after lunch"}) == 4
    assert db.count("train", {"arriveBy": "25:00"}) == 4
    # Cached results stay right on the second call.
    assert db.query("train", {"leaveAt": "09:31"}) == [2]


def test_departure_destination_honoured(db: Database) -> None:
    cons = {"departure": "cambridge", "destination": "ely", "day": "monday"}
    assert db.query("train", cons) == [0, 2]
    assert db.query("train", {**cons, "leaveAt": "06:00"}) == [2]
    assert db.count("train", {"departure": "ely", "destination": "ely"}) == 0
    assert db.satisfies("train", 2, cons)
    assert not db.satisfies("train", 1, cons)
    assert not db.satisfies("train", 99, cons)


def test_records_values_and_slots(db: Database) -> None:
    rec = db.record("hotel", 1)
    assert rec["name"] == "b hotel"
    with pytest.raises(TypeError):
        rec["name"] = "x"  # type: ignore[index]
    assert db.values("restaurant", "area") == ("Centre", "east")
    assert db.values("train", "trainID") == ("TR0001", "TR0002", "TR0003", "TR0004")
    assert db.values("hotel", "price") == ()
    assert "price" not in db.slots("hotel") and "stars" in db.slots("hotel")


def test_taxi(db: Database) -> None:
    assert db.count("taxi", {"leaveAt": "10:00", "destination": "ely"}) == 1
    assert db.query("taxi", {}) == [0]
    assert db.size("taxi") == 1
    assert db.record("taxi", 0) == db.record("taxi", 0)
    a, b = db.taxi_record("leaveAt=10:00"), db.taxi_record("leaveAt=10:00")
    assert a == b
    assert a["car type"] == f"{a['taxi_colors']} {a['taxi_types']}"
    assert a["taxi_colors"] in ("black", "white") and a["taxi_types"] in ("toyota", "skoda")
    phone = a["phone"]
    assert isinstance(phone, str) and len(phone) == 11 and phone.isdigit()
    phones = {db.taxi_record(f"k{i}")["phone"] for i in range(20)}
    assert len(phones) == 20
    assert db.values("taxi", "car type") == (
        "black toyota", "black skoda", "white toyota", "white skoda")
    # Same key, fresh Database: same taxi (no hidden randomness).
    again = Database(TABLES_WITHOUT_TAXI, TABLES["taxi"])  # type: ignore[arg-type]
    assert again.taxi_record("leaveAt=10:00") == a


def test_parse_time() -> None:
    assert parse_time("05:00") == 300
    assert parse_time("9:30") == 570
    assert parse_time("24:30") == 1470
    for bad in ("?", "", "1530", "10:5", "25:00", "10:60", "ab:cd"):
        assert parse_time(bad) is None


def test_missing_file_named(tmp_path: Path) -> None:
    root = write_db(tmp_path / "db", TABLES)
    (root / "hotel_db.json").unlink()
    with pytest.raises(DpwaError, match="hotel_db.json: database file is missing"):
        Database.load(root)


def test_corrupt_json_named(tmp_path: Path) -> None:
    root = write_db(tmp_path / "db", TABLES)
    (root / "train_db.json").write_text("[{", encoding="utf-8")
    with pytest.raises(DpwaError, match="train_db.json: not a readable JSON file") as e:
        Database.load(root)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(("domain", "data", "expected"), [
    ("restaurant", {"a": 1}, "expected a JSON list of records"),
    ("hotel", [1, 2], "expected a JSON list of records"),
    ("taxi", [], "expected a JSON object"),
])
def test_wrong_top_level_type(tmp_path: Path, domain: str, data: object, expected: str) -> None:
    root = write_db(tmp_path / "db", TABLES)
    (root / f"{domain}_db.json").write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(DpwaError, match=f"{domain}_db.json: {expected}"):
        Database.load(root)


@pytest.mark.mirror
def test_real_database(mirror_dir: Path) -> None:
    db = Database.load(mirror_dir / "db")
    assert db.size("restaurant") == 110 and db.size("hotel") == 33
    assert db.size("attraction") == 79 and db.size("train") == 2828
    both = db.count("train", {"day": "friday", "departure": "cambridge", "destination": "ely"})
    day = db.count("train", {"day": "friday"})
    assert 0 < both < day
    rows = db.query("hotel", {"area": "east", "stars": "4", "parking": "yes"})
    assert rows and all(db.record("hotel", r)["area"] == "east" for r in rows)
    assert db.record("train", db.query("train", {"trainID": "tr7075"})[0])["trainID"] == "TR7075"


def test_query_matches_brute_force_at_every_density() -> None:
    # 300, 100, 8 and 18 matching rows: each row-listing strategy of query() is used.
    rows = [{"k": str(i % m), "m": str(m)} for m in (1, 3, 40, 17) for i in range(300)]
    big = Database({"restaurant": rows})
    for m in (1, 3, 40, 17):
        for k in ("0", "1", "2"):
            cons = {"m": str(m), "k": k}
            want = [i for i, r in enumerate(rows) if r["m"] == str(m) and r["k"] == k]
            assert big.query("restaurant", cons) == want
            assert big.count("restaurant", cons) == len(want)
    assert big.query("restaurant", {}) == list(range(1200))
