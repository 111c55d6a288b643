"""Deterministic torch without touching global RNG state (contracts: randomness is explicit).

Weights are initialised inside ``seeded_init`` (the global CPU RNG is forked, seeded and restored),
and every draw during training goes through an explicit ``torch.Generator``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch


@contextlib.contextmanager
def seeded_init(seed: int) -> Iterator[None]:
    """Run a block (layer construction) under ``torch.manual_seed(seed)``, restoring the RNG after."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


@contextlib.contextmanager
def deterministic() -> Iterator[None]:
    """Enable ``torch.use_deterministic_algorithms`` for the block, restoring the old setting."""
    old = torch.are_deterministic_algorithms_enabled()
    old_warn = torch.is_deterministic_algorithms_warn_only_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(old, warn_only=old_warn)


def make_generator(seed: int) -> torch.Generator:
    """A CPU generator seeded with ``seed``."""
    g = torch.Generator()
    g.manual_seed(seed)
    return g
