"""JSON metrics files: stable key order, atomic writes."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dpwa_cli import json_files
from dpwa_cli.atomic import write_text


def write(path: str | Path, metrics: Mapping[str, Any]) -> None:
    """Write ``metrics`` as indented JSON (floats rounded to 6 places)."""
    write_text(path, json.dumps(_round(metrics), indent=2, sort_keys=True) + "\n")


def read(path: str | Path) -> dict[str, Any]:
    """Read a metrics file; one-line error naming it when missing or corrupt."""
    return json_files.read(path, "metrics file")


def _round(value: Any) -> Any:
    if isinstance(value, float):
        return round(value, 6)
    if isinstance(value, Mapping):
        return {k: _round(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_round(v) for v in value]
    return value
