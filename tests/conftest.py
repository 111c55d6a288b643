"""Shared fixtures: where the MultiWOZ mirror is, and the mirror-marked tests' skip rule."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MIRROR = REPO.parent / "shared" / "multiwoz"


@pytest.fixture(scope="session")
def mirror_dir() -> Path:
    """The read-only MultiWOZ mirror (../shared/multiwoz); tests using it are marked `mirror`."""
    if not (MIRROR / "val.json.zip").exists():
        pytest.skip(f"MultiWOZ mirror not found at {MIRROR}")
    return MIRROR
