"""Read (state, action) pairs from the processed Parquet tables for reward learning.

The tables hold one row per system turn (DESIGN §2); reward learning needs only the 392-bit state,
the action index and the dialogue's goal domains (to hold a domain out for the transfer variant).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dpwa_cli.errors import DpwaError

STATE_DIM = 392


@dataclass(frozen=True)
class Pairs:
    """Human state-action pairs: states (N, 392) uint8, actions (N,) int64, goal domains per row."""

    states: np.ndarray
    actions: np.ndarray
    domains: tuple[tuple[str, ...], ...] | None = None

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    def subset(self, mask: np.ndarray) -> Pairs:
        """The rows where ``mask`` is true."""
        doms = None
        if self.domains is not None:
            doms = tuple(d for d, keep in zip(self.domains, mask, strict=True) if keep)
        return Pairs(self.states[mask], self.actions[mask], doms)


def domain_mask(domains: Sequence[Sequence[str]], wanted: Iterable[str]) -> np.ndarray:
    """Boolean (N,): rows whose dialogue goal touches any of ``wanted``."""
    wanted = frozenset(wanted)
    return np.fromiter((not wanted.isdisjoint(d) for d in domains), dtype=bool,
                       count=len(domains))


def _read(path: Path, columns: list[str]):
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path, columns=columns)
    except FileNotFoundError:
        raise DpwaError(f"{path}: file not found (run the stage that builds it)") from None
    except (OSError, ValueError, pa.ArrowException) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise DpwaError(f"{path}: expected a Parquet table with columns "
                        f"{', '.join(columns)} ({msg})") from None


def _states(path: Path, table) -> np.ndarray:
    import pyarrow as pa

    state = table.column("state").combine_chunks()
    if not pa.types.is_fixed_size_list(state.type) or state.type.list_size != STATE_DIM:
        raise DpwaError(f"{path}: column state: expected fixed_size_list<uint8>[{STATE_DIM}], "
                        f"got {state.type}")
    if state.null_count:
        raise DpwaError(f"{path}: column state: {state.null_count} null rows")
    bits = state.flatten().to_numpy(zero_copy_only=False)
    states = np.ascontiguousarray(bits.reshape(-1, STATE_DIM).astype(np.uint8, copy=False))
    if states.size and states.max() > 1:
        raise DpwaError(f"{path}: column state: expected 0/1 bits")
    return states


def load_states(parquet_path: str | Path) -> np.ndarray:
    """The (N, 392) uint8 ``state`` column of a table (the autoencoders need nothing else)."""
    path = Path(parquet_path)
    return _states(path, _read(path, ["state"]))


def load_pairs(
    parquet_path: str | Path, exclude_domains: Iterable[str] = ()
) -> tuple[np.ndarray, np.ndarray, tuple[tuple[str, ...], ...]]:
    """Read ``state``, ``action`` and ``domains`` from a table with action indices.

    Rows of dialogues whose goal touches any of ``exclude_domains`` are dropped. Returns
    (states (N, 392) uint8, actions (N,) int64, domains (N tuples of lower-case names)).
    """
    import pyarrow as pa

    path = Path(parquet_path)
    table = _read(path, ["state", "action", "domains"])
    states = _states(path, table)
    action = table.column("action")
    if action.null_count:
        raise DpwaError(f"{path}: column action: {action.null_count} null rows (expected an "
                        "index into the action vocabulary on every row)")
    if not pa.types.is_integer(action.type):
        raise DpwaError(f"{path}: column action: expected integers, got {action.type}")
    actions = action.to_numpy().astype(np.int64)
    if actions.size and actions.min() < 0:
        raise DpwaError(f"{path}: column action: negative index {int(actions.min())}")

    domains = tuple(tuple(d or ()) for d in table.column("domains").to_pylist())
    excl = tuple(exclude_domains)
    if excl:
        keep = ~domain_mask(domains, excl)
        states, actions = states[keep], actions[keep]
        domains = tuple(d for d, k in zip(domains, keep, strict=True) if k)
    return states, actions, domains
