"""Model and checkpoint files: ``torch.save`` dicts, written atomically, read weights-only."""

from __future__ import annotations

import io
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from dpwa_cli.atomic import write_bytes
from dpwa_cli.errors import DpwaError


def save(path: str | Path, payload: Mapping) -> None:
    """Write ``payload`` (tensors and plain Python values) to ``path`` under a temporary name.

    Equal payloads give equal bytes: serialised in memory (``torch.save`` to a file records the
    file's name as the zip's root folder) after :func:`_canonical` (pickle's output depends on
    which equal strings and containers are the same object, e.g. after a resume)."""
    buffer = io.BytesIO()
    torch.save(_canonical(dict(payload)), buffer)
    write_bytes(path, buffer.getvalue())


def _canonical(obj: Any) -> Any:
    """Fresh containers and interned strings, so object identity no longer shapes the pickle."""
    if isinstance(obj, dict):
        return {_canonical(k): _canonical(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_canonical(v) for v in obj]
    if isinstance(obj, tuple):
        return tuple(_canonical(v) for v in obj)
    if type(obj) is str:
        return sys.intern(obj)
    return obj


def load(path: str | Path, what: str, hint: str = "") -> dict:
    """Read a dict written by :func:`save`; one-line DpwaError naming ``path`` (and ``what`` it
    should have been) when it is missing, corrupt, or not a dict. ``hint`` follows "not found"."""
    path = Path(path)
    if not path.is_file():
        raise DpwaError(f"{path}: {what} not found{f' ({hint})' if hint else ''}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - torch raises many types for a corrupt file
        raise DpwaError(f"{path}: corrupt or unreadable {what} ({type(err).__name__})") from None
    if not isinstance(payload, dict):
        raise DpwaError(f"{path}: not a {what} file")
    return payload
