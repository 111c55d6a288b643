"""Tests for dpwa_cli.data.convlab: loading, validation errors and reproducible saving."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest

from dpwa_cli.data.convlab import SPLITS, load_split, save_split
from dpwa_cli.errors import DpwaError

FIXTURE = Path(__file__).parent / "fixtures" / "convlab" / "tiny.json"


def _dialogues() -> dict[str, dict]:
    return json.loads(FIXTURE.read_text())


def _write_json(path: Path, data: object) -> Path:
    path.write_text(json.dumps(data))
    return path


def _zip(path: Path, members: dict[str, bytes], method: int = zipfile.ZIP_DEFLATED) -> Path:
    with zipfile.ZipFile(path, "w", compression=method) as archive:
        for name, payload in members.items():
            archive.writestr(name, payload)
    return path


def _error(path: Path) -> str:
    with pytest.raises(DpwaError) as info:
        load_split(path)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    return message


def test_splits_constant() -> None:
    assert SPLITS == ("train", "val", "test")


def test_load_plain_json_fixture() -> None:
    dialogues = load_split(FIXTURE)
    assert list(dialogues) == ["TINY001.json", "TINY002.json", "TINY003.json"]
    assert len(dialogues["TINY001.json"]["log"]) == 6
    assert dialogues["TINY002.json"]["log"][1]["dialog_act"] == {
        "Booking-Book": [["Ref", "00000003"]]
    }


def test_load_zip_made_on_the_fly(tmp_path: Path) -> None:
    path = _zip(tmp_path / "tiny.json.zip", {"tiny.json": FIXTURE.read_bytes()})
    assert load_split(path) == _dialogues()


def test_save_split_round_trip_and_is_reproducible(tmp_path: Path) -> None:
    first, second = tmp_path / "a" / "x.json.zip", tmp_path / "b" / "x.json.zip"
    save_split(_dialogues(), first)
    save_split(_dialogues(), second)
    assert first.read_bytes() == second.read_bytes()
    with zipfile.ZipFile(first) as archive:
        (info,) = archive.infolist()
    assert info.filename == "x.json"
    assert info.date_time == (1980, 1, 1, 0, 0, 0)
    loaded = load_split(first)
    assert loaded == _dialogues()
    assert list(loaded) == list(_dialogues())
    assert not [p for p in first.parent.iterdir() if p.name.startswith(".")]


def test_save_split_plain_json_and_bad_suffix(tmp_path: Path) -> None:
    save_split(_dialogues(), tmp_path / "x.json")
    assert load_split(tmp_path / "x.json") == _dialogues()
    with pytest.raises(DpwaError, match="x.txt"):
        save_split(_dialogues(), tmp_path / "x.txt")


def test_missing_file(tmp_path: Path) -> None:
    assert "not found" in _error(tmp_path / "nope.json.zip")


def test_unknown_suffix(tmp_path: Path) -> None:
    path = tmp_path / "dialogues.txt"
    path.write_text("{}")
    assert ".json.zip or .json" in _error(path)


def test_garbage_bytes_zip(tmp_path: Path) -> None:
    path = tmp_path / "garbage.json.zip"
    path.write_bytes(b"this is not a zip archive at all" * 10)
    assert "corrupt or truncated zip" in _error(path)


def test_truncated_zip(tmp_path: Path) -> None:
    good = _zip(tmp_path / "good.json.zip", {"good.json": FIXTURE.read_bytes()})
    path = tmp_path / "cut.json.zip"
    path.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    assert "corrupt or truncated zip" in _error(path)


@pytest.mark.parametrize("method", [zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
def test_corrupted_member_data(tmp_path: Path, method: int) -> None:
    """A flipped byte inside the member's data: a CRC error (stored) or a zlib/CRC error."""
    path = _zip(tmp_path / "bad.json.zip", {"bad.json": FIXTURE.read_bytes()}, method)
    with zipfile.ZipFile(path) as archive:
        (info,) = archive.infolist()
    raw = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    for offset in range(start + 20, start + 40):
        raw[offset] ^= 0xFF
    path.write_bytes(bytes(raw))
    assert "corrupt or truncated zip" in _error(path)


def test_zip_with_two_members(tmp_path: Path) -> None:
    path = _zip(tmp_path / "two.json.zip", {"a.json": b"{}", "b.json": b"{}"})
    assert "exactly one .json" in _error(path)


def test_zip_with_non_json_member(tmp_path: Path) -> None:
    path = _zip(tmp_path / "odd.json.zip", {"readme.txt": b"hello"})
    assert "exactly one .json" in _error(path)


def test_empty_files(tmp_path: Path) -> None:
    plain = tmp_path / "empty.json"
    plain.write_bytes(b"")
    assert "empty file" in _error(plain)
    zipped = tmp_path / "empty.json.zip"
    zipped.write_bytes(b"")
    assert "corrupt or truncated zip" in _error(zipped)
    assert "empty" in _error(_zip(tmp_path / "blank.json.zip", {"blank.json": b""}))


def test_invalid_json(tmp_path: Path) -> None:
    plain = tmp_path / "bad.json"
    plain.write_text('{"a": [1, 2')
    assert "invalid JSON" in _error(plain)
    zipped = _zip(tmp_path / "bad.json.zip", {"bad.json": b"{not json}"})
    assert "invalid JSON" in _error(zipped)


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin.json"
    path.write_bytes(b'{"caf\xe9": 1}')
    assert "UTF-8" in _error(path)


@pytest.mark.parametrize("data", [[1, 2], "text", 3, {}])
def test_wrong_top_level_type(tmp_path: Path, data: object) -> None:
    _error(_write_json(tmp_path / "wrong.json", data))


def test_dialogue_not_an_object(tmp_path: Path) -> None:
    message = _error(_write_json(tmp_path / "d.json", {"D1": [1]}))
    assert "dialogue D1" in message


def test_missing_goal(tmp_path: Path) -> None:
    data = _dialogues()
    del data["TINY002.json"]["goal"]
    message = _error(_write_json(tmp_path / "d.json", data))
    assert "dialogue TINY002.json" in message and "'goal'" in message


def test_missing_log(tmp_path: Path) -> None:
    data = _dialogues()
    del data["TINY003.json"]["log"]
    message = _error(_write_json(tmp_path / "d.json", data))
    assert "dialogue TINY003.json" in message and "'log'" in message


def test_turn_not_an_object(tmp_path: Path) -> None:
    data = _dialogues()
    data["TINY001.json"]["log"][2] = "hello"
    message = _error(_write_json(tmp_path / "d.json", data))
    assert "dialogue TINY001.json turn 2" in message


def test_missing_dialog_act(tmp_path: Path) -> None:
    data = _dialogues()
    del data["TINY001.json"]["log"][3]["dialog_act"]
    message = _error(_write_json(tmp_path / "d.json", data))
    assert "dialogue TINY001.json turn 3" in message and "'dialog_act'" in message


def test_unknown_domain(tmp_path: Path) -> None:
    data = _dialogues()
    data["TINY002.json"]["log"][0]["dialog_act"]["Bus-Inform"] = [["Dest", "ely"]]
    message = _error(_write_json(tmp_path / "d.json", data))
    assert "dialogue TINY002.json turn 0" in message and "'Bus'" in message


@pytest.mark.parametrize("key", ["Hotel-", "HotelInform", "Hotel-Inform-Area", "-Inform"])
def test_malformed_act_key(tmp_path: Path, key: str) -> None:
    data = _dialogues()
    data["TINY001.json"]["log"][0]["dialog_act"][key] = [["Area", "east"]]
    message = _error(_write_json(tmp_path / "d.json", data))
    assert "dialogue TINY001.json turn 0" in message


@pytest.mark.parametrize("pairs", [{"Area": "east"}, [["Area"]], [["Area", 3]], ["Area"]])
def test_malformed_slot_value_pairs(tmp_path: Path, pairs: object) -> None:
    data = _dialogues()
    data["TINY001.json"]["log"][4]["dialog_act"]["Hotel-Inform"] = pairs
    message = _error(_write_json(tmp_path / "d.json", data))
    assert "dialogue TINY001.json turn 4" in message and "Hotel-Inform" in message


@pytest.mark.mirror
@pytest.mark.parametrize(("name", "count"), [("val.json.zip", 999), ("test.json.zip", 1000)])
@pytest.mark.slow
def test_real_mirror_split_loads(mirror_dir: Path, name: str, count: int) -> None:
    dialogues = load_split(mirror_dir / name)
    assert len(dialogues) == count


@pytest.mark.mirror
def test_truncated_real_zip(tmp_path: Path, mirror_dir: Path) -> None:
    raw = (mirror_dir / "val.json.zip").read_bytes()
    path = tmp_path / "val.json.zip"
    path.write_bytes(raw[: len(raw) * 2 // 3])
    assert "corrupt or truncated zip" in _error(path)
