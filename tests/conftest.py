"""Shared fixtures: where the MultiWOZ mirror is (and the mirror-marked tests' skip rule), the
tiny world (tests/fixtures/tiny_world.py: its DB, a rule DST on it, its simulator resources),
and one torch thread; importing dpwa_cli first pins the numeric libraries' threads."""

from __future__ import annotations

from pathlib import Path

import pytest

# before any test module loads numpy: one thread per library, as every stage and `dpwa` command
# runs (dpwa_cli/threads.py)
import dpwa_cli  # noqa: F401

REPO = Path(__file__).resolve().parents[1]
MIRROR = REPO.parent / "shared" / "multiwoz"


@pytest.fixture(scope="session")
def mirror_dir() -> Path:
    """The read-only MultiWOZ mirror (../shared/multiwoz); tests using it are marked `mirror`."""
    if not (MIRROR / "val.json.zip").exists():
        pytest.skip(f"MultiWOZ mirror not found at {MIRROR}")
    return MIRROR


@pytest.fixture(scope="module")
def one_thread():
    """Tiny networks run fastest (and steadiest on a shared machine) on one thread; modules
    with tiny torch models use it (``pytestmark = pytest.mark.usefixtures("one_thread")``)."""
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def res():
    """The tiny world's simulator resources, goals sampled from its goal model (one per module)."""
    from tests.fixtures.tiny_world import tiny_resources

    return tiny_resources(goal_model=True)


@pytest.fixture(scope="module")
def fixed_res():
    """The tiny world's simulator resources, its four goals in turn (one per module)."""
    from tests.fixtures.tiny_world import tiny_resources

    return tiny_resources()


@pytest.fixture(scope="module")
def world_db():
    """The tiny world's DB (tests/fixtures/tiny_world.py; one per module)."""
    from tests.fixtures.tiny_world import tiny_db

    return tiny_db()


@pytest.fixture(scope="module")
def world_dst(world_db):
    """A rule DST on the tiny world's DB, values normalised against it (one per module)."""
    from dpwa_cli.multiwoz.dst import RuleDST, ValueNormalizer

    return RuleDST(ValueNormalizer.from_database(world_db), world_db)
