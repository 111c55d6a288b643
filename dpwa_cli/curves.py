"""The learning-curve TSV every trainer writes (agents' ``curve.tsv``, the reward's plot).

One row per evaluation (or epoch); the columns are the first row's keys; ints and strings as
``str``, floats as ``%.6g``, missing values empty. The file is rewritten whole and atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from dpwa_cli.atomic import write_text


def write_curve(path: str | Path, rows: Sequence[Mapping]) -> None:
    """Write ``rows`` as TSV to ``path`` (nothing is written when there are no rows)."""
    if not rows:
        return
    cols = list(rows[0])
    lines = ["\t".join(cols)]
    for row in rows:
        lines.append("\t".join(_cell(row.get(c)) for c in cols))
    write_text(path, "\n".join(lines) + "\n")


def _cell(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)
