"""Load what the train and evaluate stages wrote, and aggregate it over seeds.

* ``metrics/eval/<pair>.json``: one evaluated pair (or a baseline such as ``rule``): per-seed and
  mean/std values of :data:`EVAL_KEYS`, plus the settings it ran with (frames, seeds, dialogues,
  profile, split map). Values may be null.
* ``curve.tsv`` in a seed directory (:meth:`~dpwa_cli.layout.Layout.seed_dir`): one seed's
  learning curve, one row per evaluation (column ``frames`` and numeric columns such as
  ``success``, ``turns``, ``reward_monitor``; an empty cell is a missing value).

Seeds are aggregated on the frames all of them reached (the common frames); the std is the
population std over the seeds that have a value at that frame (0 for a single seed).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from dpwa_cli.atomic import write_text
from dpwa_cli.errors import DpwaError
from dpwa_cli.layout import CURVE_FILE, json_file, seed_dir_name

#: the evaluation keys of ``metrics/eval/<pair>.json``'s ``mean``/``std``/``per_seed``
EVAL_KEYS = ("success", "complete", "inform_f1", "book_rate", "turns", "system_actions")
_SEED_DIR = re.compile(r"seed(\d+)")


# --------------------------------------------------------------------------------- evaluations
def load_eval(path: str | Path) -> dict[str, Any] | None:
    """One evaluation file, or None when it does not exist; DpwaError naming it when corrupt."""
    data = load_json_object(path, "evaluation")
    if data is None:
        return None
    for key in ("mean", "std"):
        if key in data and not isinstance(data[key], dict | type(None)):
            raise DpwaError(f"{path}: '{key}' must be an object of metric values")
    if not isinstance(data.get("mean"), dict):
        raise DpwaError(f"{path}: evaluation file has no 'mean' object")
    for key in ("mean", "std"):
        for name, value in (data.get(key) or {}).items():
            if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)):
                raise DpwaError(f"{path}: {key}.{name} must be a number or null, got {value!r}")
    return data


def load_evals(eval_dir: str | Path) -> dict[str, dict[str, Any]]:
    """Every ``<name>.json`` under ``eval_dir`` keyed by ``<name>`` (none if the dir is absent)."""
    eval_dir = Path(eval_dir)
    if not eval_dir.is_dir():
        return {}
    out = {}
    for path in sorted(eval_dir.glob("*.json")):
        data = load_eval(path)
        if data is not None:
            out[path.stem] = data
    return out


def value(entry: Mapping[str, Any] | None, key: str, stat: str = "mean") -> float | None:
    """``entry[stat][key]`` as a float, None when absent, null or NaN."""
    if entry is None:
        return None
    v = (entry.get(stat) or {}).get(key)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    return float(v)


# ------------------------------------------------------------------------------------- curves
def read_curve(path: str | Path) -> pd.DataFrame:
    """One seed's ``curve.tsv``: column ``frames`` (int, unique) and its numeric columns.

    Strict, as the trainer writes it whole: every row has the header's fields, every cell is a
    number or empty, the file ends with a newline; anything else (a truncated or hand-edited
    file) is a DpwaError naming the file and line, never a silently dropped row or column."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DpwaError(f"{path}: curve file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DpwaError(f"{path}: corrupt curve file ({type(exc).__name__})") from None
    if not text.strip():
        raise DpwaError(f"{path}: corrupt curve file (empty)")
    lines = text.split("\n")
    if lines[-1] != "":
        raise DpwaError(f"{path}: line {len(lines)}: truncated (no newline at the end of the file)")
    header = lines[0].split("\t")
    if "frames" not in header:
        raise DpwaError(f"{path}: curve file has no 'frames' column")
    if len(set(header)) != len(header) or "" in header:
        raise DpwaError(f"{path}: line 1: empty or repeated column names ({lines[0]!r})")
    if len(lines) < 3:
        raise DpwaError(f"{path}: curve file has a header but no rows")
    rows = []
    for number, line in enumerate(lines[1:-1], start=2):
        cells = line.split("\t")
        if len(cells) != len(header):
            raise DpwaError(f"{path}: line {number}: {len(cells)} field{'s' * (len(cells) != 1)}, "
                            f"expected {len(header)} "
                            f"({', '.join(header)}): truncated or malformed row")
        rows.append([_number(c, path, number, col) for c, col in zip(cells, header, strict=True)])
    df = pd.DataFrame(rows, columns=header, dtype="float64")
    frames = df["frames"]
    if frames.isna().any() or (frames != frames.round()).any():
        raise DpwaError(f"{path}: 'frames' must be whole numbers in every row")
    if frames.duplicated().any():
        raise DpwaError(f"{path}: 'frames' repeats a value")
    out = pd.concat([frames.astype("int64").rename("frames"), df.drop(columns="frames")], axis=1)
    return out.sort_values("frames").reset_index(drop=True)


def _number(cell: str, path: Path, line: int, column: str) -> float:
    if cell == "":
        return math.nan
    try:
        return float(cell)
    except ValueError:
        if column == "frames":
            raise DpwaError(f"{path}: 'frames' must be whole numbers in every row (line {line}: "
                            f"{cell!r})") from None
        raise DpwaError(f"{path}: line {line}: {column} is not a number ({cell!r})") from None


def seed_curves(policy_dir: str | Path, pair: str) -> dict[int, pd.DataFrame]:
    """The curves of every seed of ``pair`` (``<policy_dir>/<pair>/seed<k>/curve.tsv``) by seed."""
    pair_dir = Path(policy_dir) / pair
    found = []
    if pair_dir.is_dir():
        for sub in pair_dir.iterdir():
            m = _SEED_DIR.fullmatch(sub.name)
            if m and (sub / CURVE_FILE).is_file():
                found.append((int(m.group(1)), sub / CURVE_FILE))
    return {seed: read_curve(path) for seed, path in sorted(found)}


def named_seed_curves(policy_dir: str | Path, pair: str, seeds: Sequence[int],
                      min_rows: int, budget: int | None = None,
                      budget_from: str = "its evaluation") -> dict[int, pd.DataFrame]:
    """The curves of exactly ``seeds`` of ``pair`` (a seed folder not named is never read); a
    missing curve, one with fewer than ``min_rows`` evaluations (cut short), or one whose last
    evaluation is not at ``budget`` frames (the trained budget ``budget_from`` names: a curve of
    another run) is a DpwaError naming the file."""
    out = {}
    for seed in seeds:
        path = Path(policy_dir) / pair / seed_dir_name(seed) / CURVE_FILE
        curve = read_curve(path)
        if len(curve) < min_rows:
            raise DpwaError(f"{path}: {len(curve)} evaluation{'s' * (len(curve) != 1)}, expected "
                            f"at least {min_rows} (one per train.eval_every frames of the "
                            "trained budget, and frame 0): a short curve")
        last = int(curve["frames"].max())
        if budget is not None and last != budget:
            raise DpwaError(f"{path}: evaluations up to {last:,} frames, expected the trained "
                            f"budget of {budget:,} frames ({budget_from}): a curve of another "
                            "budget")
        out[seed] = curve
    return out


def curve_pairs(policy_dir: str | Path) -> list[str]:
    """The pairs under ``policy_dir`` with at least one seed's curve, sorted."""
    policy_dir = Path(policy_dir)
    if not policy_dir.is_dir():
        return []
    return sorted(p.name for p in policy_dir.iterdir()
                  if p.is_dir() and any(_SEED_DIR.fullmatch(s.name) and (s / CURVE_FILE).is_file()
                                        for s in p.iterdir()))


def aggregate_curves(curves: Mapping[int, pd.DataFrame], name: str = "curve") -> pd.DataFrame:
    """Mean and std over seeds at the common frames.

    Columns: ``frames``, then ``<col>_mean`` and ``<col>_std`` for every numeric column all seeds
    have (in the first seed's order), then ``seeds`` (how many seeds were aggregated). A column's
    mean/std at a frame use the seeds with a value there (NaN when none has one).
    """
    if not curves:
        raise DpwaError(f"{name}: no seed curves to aggregate")
    frames_list = list(curves.values())
    common = set(frames_list[0]["frames"])
    for df in frames_list[1:]:
        common &= set(df["frames"])
    if not common:
        raise DpwaError(f"{name}: the seeds' curves share no evaluation frame")
    frames = sorted(common)
    columns = [c for c in frames_list[0].columns
               if c != "frames" and all(c in df.columns for df in frames_list[1:])]
    out = {"frames": pd.Series(frames, dtype="int64")}
    for col in columns:
        stacked = pd.concat([df.set_index("frames").loc[frames, col].reset_index(drop=True)
                             for df in frames_list], axis=1).astype("float64")
        out[f"{col}_mean"] = stacked.mean(axis=1, skipna=True)
        out[f"{col}_std"] = stacked.std(axis=1, skipna=True, ddof=0)
    out["seeds"] = pd.Series([len(curves)] * len(frames), dtype="int64")
    return pd.DataFrame(out)


def pair_curve(policy_dir: str | Path, pair: str) -> pd.DataFrame | None:
    """The aggregated curve of ``pair``, or None when it has no seed curve."""
    curves = seed_curves(policy_dir, pair)
    return aggregate_curves(curves, f"{Path(policy_dir) / pair}") if curves else None


def all_curves(policy_dir: str | Path) -> dict[str, pd.DataFrame]:
    """Aggregated curves of every pair under ``policy_dir``."""
    return {pair: pair_curve(policy_dir, pair) for pair in curve_pairs(policy_dir)}


def curve_tsv(curve: pd.DataFrame) -> str:
    """An aggregated curve as TSV text (6 significant digits, empty cell for a missing value)."""
    lines = ["\t".join(curve.columns)]
    for row in curve.itertuples(index=False):
        lines.append("\t".join(_cell(v) for v in row))
    return "\n".join(lines) + "\n"


def write_curve_tsv(path: str | Path, curve: pd.DataFrame) -> None:
    write_text(path, curve_tsv(curve))


def _cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


# ------------------------------------------------------------------- reward models and data
#: the reward models the pipeline trains, in the order the report lists them
REWARD_MODELS = ("gan-vae-full", "gan-vae-nohotel", "gan-ae-full", "gan-ae-nohotel")


def load_json_object(path: str | Path, kind: str = "metrics") -> dict[str, Any] | None:
    """A JSON object file, None when missing; DpwaError naming it when corrupt or not an object."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DpwaError(f"{path}: corrupt {kind} file ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise DpwaError(f"{path}: {kind} file must hold a JSON object")
    return data


def load_reward_metrics(reward_dir: str | Path) -> dict[str, dict[str, Any]]:
    """``metrics/reward/<name>.json`` by name: the known models first, then any other, sorted."""
    reward_dir = Path(reward_dir)
    if not reward_dir.is_dir():
        return {}
    names = [p.stem for p in sorted(reward_dir.glob("*.json"))]
    ordered = [n for n in REWARD_MODELS if n in names] + [n for n in names if n not in REWARD_MODELS]
    out = {}
    for name in ordered:
        data = load_json_object(reward_dir / json_file(name))
        if data is not None:
            out[name] = data
    return out
