"""``dpwa compare [EXPERIMENT ...]``: DVC experiments side by side, pairs as rows, each
experiment's success in each world as columns, the parameters that differ on top.

Read through DVC's Python API (``dvc.api.exp_show``, the rows ``dvc exp show`` prints, as
dicts), never by parsing a printed table; the numbers are those of the report's headline file
(``reports/headline.json``: {world: {pair: success}}), the only file the project declares as
DVC metrics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rich.table import Table

from dpwa_cli.errors import DpwaError
from dpwa_cli.layout import BASELINES, HEADLINE_FILE, PAIRS, Layout

#: how a headline column may be named in exp_show's rows (DVC prefixes the file on a clash)
HEADLINE_PATH = (Layout(Path()).reports_dir / HEADLINE_FILE).as_posix()
_ROW_KEYS = ("Experiment", "rev", "typ", "Created", "parent", "State", "Executor")


def experiment_rows(root: Path) -> list[dict[str, Any]]:
    """Every row ``dvc exp show`` has for the project at ``root`` (workspace, HEAD and HEAD's
    experiments), from ``dvc.api.exp_show``; DpwaError when DVC cannot read it."""
    import dvc.api
    from dvc.exceptions import DvcException

    try:
        return dvc.api.exp_show(repo=str(root))
    except DvcException as exc:
        raise DpwaError(f"{root}: DVC cannot list its experiments ({exc})") from None


def label(row: Mapping[str, Any]) -> str:
    """An experiment's name (its rev for the workspace and the baseline commit)."""
    return str(row.get("Experiment") or row.get("rev"))


def select(rows: Sequence[Mapping[str, Any]], names: Sequence[str]) -> list[Mapping[str, Any]]:
    """The rows named (experiment name, rev or its prefix, ``workspace``) in that order; with no
    names, every experiment of HEAD, or the workspace and HEAD when there is none."""
    if not names:
        exps = [r for r in rows if r.get("typ") != "baseline"]
        return exps or list(rows)
    out = []
    for name in names:
        found = [r for r in rows if name in (r.get("Experiment"), r.get("rev"))] or \
            [r for r in rows if len(name) >= 4 and str(r.get("rev") or "").startswith(name)]
        if len(found) != 1:
            have = ", ".join(label(r) for r in rows) or "none"
            why = "no experiment" if not found else "more than one experiment"
            raise DpwaError(f"experiment {name!r}: {why} of that name (experiments: {have}; "
                            "`dvc exp show` lists them)")
        out.append(found[0])
    return out


def _headline(row: Mapping[str, Any], world: str, pair: str) -> Any:
    key = f"{world}.{pair}"
    return row.get(key, row.get(f"{HEADLINE_PATH}:{key}"))


def worlds_of(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The worlds the selected rows have headline numbers for (home world first, as written)."""
    found: dict[str, None] = {}
    for row in rows:
        for key in row:
            name = key.removeprefix(f"{HEADLINE_PATH}:")
            world, _, pair = name.partition(".")
            if pair in PAIRS or pair in BASELINES:
                found.setdefault(world)
    return sorted(found, key=lambda w: (w != "paper", w))


def differing(rows: Sequence[Mapping[str, Any]], param_keys: Sequence[str]) -> dict[str, list]:
    """param -> its value in each row, for the params whose values differ between the rows."""
    out = {}
    for key in param_keys:
        values = [row.get(key) for row in rows]
        if any(v != values[0] for v in values[1:]):
            out[key] = values
    return out


def _cell(v: Any) -> str:
    """A success rate (3 decimals); ``—`` where the experiment has none (DVC's ``!``)."""
    if isinstance(v, int | float) and not isinstance(v, bool):
        return f"{v:.3f}"
    return "—" if v in (None, "!", "") else str(v)


def _param(v: Any) -> str:
    """A parameter's value as written (DVC's API gives numbers as floats: 20000.0 is 20,000)."""
    if isinstance(v, float) and v.is_integer():
        return f"{int(v):,}"
    if isinstance(v, int | float) and not isinstance(v, bool):
        return f"{v:,}" if isinstance(v, int) else f"{v:g}"
    return "—" if v is None else str(v)


def compare_table(rows: Sequence[Mapping[str, Any]], param_keys: Sequence[str]) -> Table:
    """Pairs as rows, a column per experiment and world; first the params that differ."""
    worlds = worlds_of(rows)
    if not worlds:
        raise DpwaError(f"no experiment has {HEADLINE_PATH} (run the pipeline: `dvc exp run`)")
    table = Table("pair", title="success by experiment and world (dvc.api.exp_show; "
                                f"{HEADLINE_PATH})")
    for r in rows:
        for w in worlds:
            table.add_column(f"{label(r)}\n{w}", justify="right")
    for key, values in differing(rows, param_keys).items():
        table.add_row(key, *[v for value in values for v in
                             [_param(value), *([""] * (len(worlds) - 1))]], style="bold")
    table.add_section()
    for pair in [*PAIRS, *BASELINES]:
        cells = [_headline(r, w, pair) for r in rows for w in worlds]
        if any(c not in (None, "!") for c in cells):
            table.add_row(pair, *[_cell(c) for c in cells])
    return table


def param_keys_of(rows: Sequence[Mapping[str, Any]], params: Mapping[str, Any]) -> list[str]:
    """The flattened keys of ``params`` (the project's params.yaml) the rows carry."""
    flat: list[str] = []

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, Mapping):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        else:
            flat.append(prefix)

    walk("", params)
    present = {k for r in rows for k in r} - set(_ROW_KEYS)
    return [k for k in flat if k in present or f"params.yaml:{k}" in present]

