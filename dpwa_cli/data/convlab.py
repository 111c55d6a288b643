"""Read and write MultiWOZ splits in ConvLab's act-annotated format, validating at the boundary.

A split is a JSON object ``{dialogue_id: {"goal": {...}, "log": [turn, ...]}}``, stored either as
a plain ``.json`` file or as a ``.json.zip`` archive holding exactly one ``.json`` member. Every
turn carries a ``dialog_act`` dict ``{"Domain-Intent": [[slot, value], ...]}``. ``load_split``
checks that shape for every dialogue, so the code that consumes the dialogues can trust it; any
problem is one ``DpwaError`` line naming the file (and dialogue id and turn index).
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path

from dpwa_cli.atomic import atomic_path
from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.ontology import DA_DOMAINS

SPLITS: tuple[str, ...] = ("train", "val", "test")

_DA_DOMAINS = frozenset(DA_DOMAINS)
# A fixed timestamp (the earliest a zip can store) makes save_split byte-for-byte reproducible.
_ZIP_DATE_TIME = (1980, 1, 1, 0, 0, 0)


def load_split(path: Path) -> dict[str, dict]:
    """Load and validate a ConvLab split (``.json.zip`` with one json inside, or ``.json``)."""
    path = Path(path)
    data = _parse_json(path, _read_bytes(path))
    if not isinstance(data, dict):
        raise DpwaError(f"{path}: expected a JSON object of dialogues, got {type(data).__name__}")
    if not data:
        raise DpwaError(f"{path}: expected at least one dialogue, got an empty object")
    for dialogue_id, dialogue in data.items():
        _check_dialogue(path, dialogue_id, dialogue)
    return data


def save_split(dialogues: Mapping[str, dict], path: Path) -> None:
    """Atomically write ``dialogues`` in ConvLab format, reproducibly (same input, same bytes).

    ``<name>.json.zip`` holds a single member ``<name>.json``; a ``.json`` path is written plain.
    Dialogues keep their insertion order.
    """
    path = Path(path)
    zipped = path.name.endswith(".json.zip")
    if not zipped and not path.name.endswith(".json"):
        raise DpwaError(f"{path}: expected a file name ending in .json.zip or .json")
    payload = json.dumps(dict(dialogues), ensure_ascii=False).encode("utf-8")
    with atomic_path(path) as tmp:
        if zipped:
            info = zipfile.ZipInfo(path.name[: -len(".zip")], date_time=_ZIP_DATE_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # unix, so the bytes do not depend on the writing platform
            info.external_attr = 0o644 << 16
            with zipfile.ZipFile(tmp, "w") as archive:
                archive.writestr(info, payload)
        else:
            tmp.write_bytes(payload)


def _read_bytes(path: Path) -> bytes:
    """The JSON bytes of a split file: the one member of a zip, or the file itself."""
    if not path.is_file():
        raise DpwaError(f"{path}: split file not found")
    if path.name.endswith(".zip"):
        return _read_zip_member(path)
    if path.name.endswith(".json"):
        return path.read_bytes()
    raise DpwaError(f"{path}: expected a file name ending in .json.zip or .json")


def _read_zip_member(path: Path) -> bytes:
    """Read the single ``.json`` member of a zip; corrupt or truncated archives become DpwaError."""
    try:
        with zipfile.ZipFile(path) as archive:
            members = [info for info in archive.infolist() if not info.is_dir()]
            if len(members) != 1 or not members[0].filename.endswith(".json"):
                names = [info.filename for info in members]
                raise DpwaError(f"{path}: expected exactly one .json file inside, found {names}")
            return archive.read(members[0])
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
        raise DpwaError(f"{path}: corrupt or truncated zip archive ({_one_line(exc)})") from None


def _parse_json(path: Path, raw: bytes) -> object:
    """Decode UTF-8 JSON, turning any decoding problem into one DpwaError line."""
    if not raw.strip():
        raise DpwaError(f"{path}: empty file, expected a JSON object of dialogues")
    try:
        return json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise DpwaError(f"{path}: not UTF-8 text ({_one_line(exc)})") from None
    except json.JSONDecodeError as exc:
        raise DpwaError(f"{path}: invalid JSON ({_one_line(exc)})") from None


def _check_dialogue(path: Path, dialogue_id: str, dialogue: object) -> None:
    """Check one dialogue: a dict with a ``goal`` dict and a ``log`` list of valid turns."""
    where = f"{path}: dialogue {dialogue_id}"
    if not isinstance(dialogue, dict):
        raise DpwaError(f"{where}: expected an object, got {type(dialogue).__name__}")
    if not isinstance(dialogue.get("goal"), dict):
        raise DpwaError(f"{where}: expected a 'goal' object")
    log = dialogue.get("log")
    if not isinstance(log, list):
        raise DpwaError(f"{where}: expected a 'log' list of turns")
    for index, turn in enumerate(log):
        if not isinstance(turn, dict):
            raise DpwaError(f"{where} turn {index}: expected an object, got {type(turn).__name__}")
        acts = turn.get("dialog_act")
        if not isinstance(acts, dict):
            raise DpwaError(f"{where} turn {index}: expected a 'dialog_act' object")
        for key, pairs in acts.items():
            _check_act(f"{where} turn {index}", key, pairs)


def _check_act(where: str, key: str, pairs: object) -> None:
    """Check one ``"Domain-Intent": [[slot, value], ...]`` entry of a dialogue act."""
    domain, dash, intent = key.partition("-")
    if not dash or not intent or "-" in intent:
        raise DpwaError(f"{where}: dialogue-act key {key!r} is not 'Domain-Intent'")
    if domain not in _DA_DOMAINS:
        raise DpwaError(
            f"{where}: unknown dialogue-act domain {domain!r} in {key!r} "
            f"(expected one of {', '.join(DA_DOMAINS)})"
        )
    if not isinstance(pairs, list):
        raise DpwaError(f"{where}: {key!r} expected a list of [slot, value] pairs")
    for pair in pairs:
        if not (
            isinstance(pair, list)
            and len(pair) == 2
            and isinstance(pair[0], str)
            and isinstance(pair[1], str)
        ):
            raise DpwaError(f"{where}: {key!r} expected [slot, value] string pairs, got {pair!r}")


def _one_line(exc: BaseException) -> str:
    """An exception's message flattened onto one line."""
    return " ".join(str(exc).split()) or type(exc).__name__
