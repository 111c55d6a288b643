"""Reading the JSON artifacts and inputs (DBs, vocabulary, goal model, metrics) at the boundary."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dpwa_cli.errors import DpwaError


def read(path: str | Path, what: str) -> Any:
    """The parsed JSON of ``path``; one-line DpwaError naming it when missing or unreadable."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DpwaError(f"{path}: {what} is missing (file not found)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        detail = " ".join(str(exc).split())
        raise DpwaError(f"{path}: not a readable JSON file ({detail})") from None
