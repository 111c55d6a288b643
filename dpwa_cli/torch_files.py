"""Model and checkpoint files: ``torch.save`` dicts, written atomically, read weights-only."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import torch

from dpwa_cli.atomic import atomic_path
from dpwa_cli.errors import DpwaError


def save(path: str | Path, payload: Mapping) -> None:
    """Write ``payload`` (tensors and plain Python values) to ``path`` under a temporary name."""
    with atomic_path(path) as tmp:
        torch.save(dict(payload), tmp)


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
