"""The per-dialogue table of a final evaluation: one row per seed, world and goal (Parquet).

Written by the evaluate and baseline stages beside their eval file
(``metrics/dialogues/<pair>.parquet``), read by the report and ``dpwa failures``. Rows are in
(world, seed, goal) order, the world in evaluation order; ``goal`` is the goal's index among the
final evaluation's goals (the same goal for every seed and pair of one world).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from dpwa_cli.atomic import atomic_path
from dpwa_cli.errors import DpwaError
from dpwa_cli.failures.causes import CAUSES
from dpwa_cli.failures.record import Played

SCHEMA = pa.schema([
    pa.field("seed", pa.int32(), nullable=False),        # the training seed (baselines: 0)
    pa.field("world", pa.string(), nullable=False),      # the world it was played and judged in
    pa.field("goal", pa.int32(), nullable=False),        # goal index in the final evaluation
    pa.field("domains", pa.list_(pa.string()), nullable=False),  # the goal's domains, in order
    pa.field("success", pa.bool_(), nullable=False),
    pa.field("complete", pa.bool_(), nullable=False),
    pa.field("inform_precision", pa.float64()),          # null: nothing to score
    pa.field("inform_recall", pa.float64()),
    pa.field("book_rate", pa.float64()),
    pa.field("turns", pa.int32(), nullable=False),       # user + system turns
    pa.field("system_actions", pa.int32(), nullable=False),
    pa.field("capped", pa.bool_(), nullable=False),
    pa.field("cause", pa.string()),                      # the primary cause; null: a success
    pa.field("secondary", pa.list_(pa.string()), nullable=False),  # the other causes
])
#: Parquet key-value metadata naming the table's kind (checked on reading)
KIND = {b"dpwa": b"dialogues/1"}


def rows_of(played: Sequence[Played], seed: int, world: str, goal_base: int) -> list[dict]:
    """Table rows of one seed's dialogues in one world (``goal_base``: the first goal's seed)."""
    out = []
    for p in played:
        m, d = p.metrics, p.diagnosis
        out.append({"seed": int(seed), "world": world, "goal": p.episode_seed - goal_base,
                    "domains": list(p.domains), "success": bool(m.success),
                    "complete": bool(m.complete), "inform_precision": m.inform_precision,
                    "inform_recall": m.inform_recall, "book_rate": m.book_rate,
                    "turns": int(m.turns), "system_actions": int(m.system_actions),
                    "capped": bool(m.capped), "cause": d.primary, "secondary": list(d.secondary)})
    return out


def write(path: str | Path, rows: Iterable[Mapping]) -> None:
    """The rows as one Parquet file, written whole under a temporary name."""
    rows = list(rows)
    table = pa.Table.from_pylist(rows, schema=SCHEMA).replace_schema_metadata(KIND)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def read(path: str | Path) -> pa.Table:
    """A per-dialogue table; DpwaError naming the file when it is missing, corrupt, of another
    schema, or names a cause :data:`~dpwa_cli.failures.causes.CAUSES` does not know."""
    path = Path(path)
    if not path.is_file():
        raise DpwaError(f"{path}: per-dialogue table not found (re-run its evaluate stage)")
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise DpwaError(f"{path}: corrupt per-dialogue table ({type(exc).__name__})") from None
    if (table.schema.metadata or {}).get(b"dpwa") != KIND[b"dpwa"] or \
            not table.schema.remove_metadata().equals(SCHEMA):
        raise DpwaError(f"{path}: not a per-dialogue table (expected the columns "
                        f"{', '.join(SCHEMA.names)}; re-run its evaluate stage)")
    known = set(CAUSES)
    for column in ("cause", "secondary"):
        values = table.column(column).to_pylist()
        flat = [c for v in values for c in ((v or []) if column == "secondary" else [v])
                if c is not None]
        unknown = sorted(set(flat) - known)
        if unknown:
            raise DpwaError(f"{path}: {column} {unknown[0]!r}: expected one of {', '.join(CAUSES)}")
    for i, (won, cause) in enumerate(zip(table.column("success").to_pylist(),
                                         table.column("cause").to_pylist(), strict=True)):
        if won == (cause is not None):
            raise DpwaError(f"{path}: row {i}: expected a primary cause exactly when the "
                            f"dialogue failed (success {won}, cause {cause!r})")
    return table
