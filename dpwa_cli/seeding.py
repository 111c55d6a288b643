"""Seeding and torch run settings shared by every trainer (agents/ and reward/ alike).

Randomness is explicit (contracts): each run draws from generators made here from its seed —
:func:`torch_generator` for torch draws, :func:`numpy_rng` for numpy streams keyed by a
per-trainer stream number — and layer construction that needs the global torch RNG runs inside
:func:`seeded_init`, which restores it afterwards.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np
import torch


def torch_generator(seed: int) -> torch.Generator:
    """A CPU ``torch.Generator`` seeded with ``seed``."""
    g = torch.Generator()
    g.manual_seed(seed)
    return g


def numpy_rng(seed: int, stream: int) -> np.random.Generator:
    """The numpy generator of run ``seed``'s stream ``stream`` (a constant naming the trainer,
    e.g. 0x64716E "dqn"), so trainers sharing a seed draw independent numbers."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(stream,)))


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


def configure_torch(threads: int) -> None:
    """Single-process speed settings: ``threads`` intra-op threads, denormals flushed to zero.

    Adam moments of rarely-used weights decay into denormal floats, which are ~10x slower on x86.
    """
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
