"""Parquet schema and I/O of the state–action tables (one row per system turn)."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from dpwa_cli.atomic import atomic_path
from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.state import STATE_DIM

STATE_TYPE = pa.list_(pa.uint8(), STATE_DIM)

SCHEMA = pa.schema(
    [
        pa.field("dialogue_id", pa.string(), nullable=False),
        pa.field("turn", pa.int32(), nullable=False),  # index of the system turn in the log
        pa.field("domains", pa.list_(pa.string()), nullable=False),
        pa.field("state", STATE_TYPE, nullable=False),
        pa.field("user_act", pa.string(), nullable=False),  # JSON of the preceding user act
        pa.field("system_act", pa.list_(pa.string()), nullable=False),  # sorted atoms
        pa.field("next_state", STATE_TYPE, nullable=False),
        pa.field("done", pa.bool_(), nullable=False),
    ]
)
ACTION_FIELD = pa.field("action", pa.int32(), nullable=False)
SCHEMA_WITH_ACTION = SCHEMA.append(ACTION_FIELD)


def build_table(rows: Iterable[Mapping], metadata: Mapping[str, str]) -> pa.Table:
    """Rows (dicts with the SCHEMA fields; states as uint8 arrays) -> a sorted table."""
    rows = sorted(rows, key=lambda r: (r["dialogue_id"], r["turn"]))
    cols: dict[str, list] = {name: [] for name in SCHEMA.names}
    for r in rows:
        for name in SCHEMA.names:
            cols[name].append(r[name])
    states = _state_array(cols.pop("state"))
    next_states = _state_array(cols.pop("next_state"))
    arrays = {
        "dialogue_id": pa.array(cols["dialogue_id"], pa.string()),
        "turn": pa.array(cols["turn"], pa.int32()),
        "domains": pa.array(cols["domains"], pa.list_(pa.string())),
        "state": states,
        "user_act": pa.array(cols["user_act"], pa.string()),
        "system_act": pa.array(cols["system_act"], pa.list_(pa.string())),
        "next_state": next_states,
        "done": pa.array(cols["done"], pa.bool_()),
    }
    table = pa.Table.from_arrays([arrays[n] for n in SCHEMA.names], schema=SCHEMA)
    return table.replace_schema_metadata({k: str(v) for k, v in metadata.items()})


def _state_array(states: list) -> pa.FixedSizeListArray:
    flat = np.asarray(states, dtype=np.uint8).reshape(-1) if states else np.zeros(0, np.uint8)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat, pa.uint8()), STATE_DIM)


def write(table: pa.Table, path: str | Path) -> None:
    """Write a table atomically (temporary name, then rename)."""
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def read(path: str | Path, with_action: bool = False,
         columns: Sequence[str] | None = None) -> pa.Table:
    """Read a table (all of it, or only ``columns``), checking the schema of what is read.

    The one Parquet reader of the project (stages, agents' human data, reward learning). Checks:
    each column has its SCHEMA type (``action`` included when ``with_action`` or requested), no
    nulls, and state columns hold 0/1 bits. Errors are one line naming the file.
    """
    path = Path(path)
    if not path.exists():
        raise DpwaError(f"{path}: table not found (run `dvc repro` for the stage that builds it)")
    try:
        schema = pq.read_schema(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise DpwaError(f"{path}: not a readable Parquet file ({exc})") from None
    if columns is None:
        expected = list(SCHEMA_WITH_ACTION if with_action else SCHEMA)
    else:
        expected = [_field(path, name) for name in columns]
    for field in expected:
        if field.name not in schema.names or schema.field(field.name).type != field.type:
            raise DpwaError(f"{path}: expected column {field.name} of type {field.type}")
    try:
        table = pq.read_table(path, columns=None if columns is None else list(columns))
    except (pa.ArrowInvalid, OSError) as exc:
        raise DpwaError(f"{path}: not a readable Parquet file ({exc})") from None
    for field in expected:
        col = table.column(field.name)
        if col.null_count:
            raise DpwaError(f"{path}: column {field.name}: {col.null_count} null rows")
        if field.type == STATE_TYPE and len(col) and states(table, field.name).max() > 1:
            raise DpwaError(f"{path}: column {field.name}: expected 0/1 bits")
    return table


def _field(path: Path, name: str) -> pa.Field:
    if name not in SCHEMA_WITH_ACTION.names:
        raise DpwaError(f"{path}: no column {name} in the table schema "
                        f"({', '.join(SCHEMA_WITH_ACTION.names)})")
    return SCHEMA_WITH_ACTION.field(name)


def states(table: pa.Table, column: str = "state") -> np.ndarray:
    """The (N, 392) uint8 matrix of a state column, without copying row by row."""
    col = table.column(column).combine_chunks()
    return col.flatten().to_numpy(zero_copy_only=False).reshape(-1, STATE_DIM)


def metadata(table: pa.Table) -> dict[str, str]:
    """Schema metadata (dataset version, split map) as str -> str."""
    raw = table.schema.metadata or {}
    return {k.decode(): v.decode() for k, v in raw.items()}


def user_act(row_json: str) -> dict:
    """Decode the JSON user act stored in a row."""
    return json.loads(row_json)
