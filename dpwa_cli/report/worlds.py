"""The table of every policy's success in each simulated world and under each external judge.

* Worlds: ``metrics/eval/<pair>.json`` holds, besides its home-world numbers at the top level, a
  ``worlds`` object ``{world: {mean, std, per_seed}}`` (the evaluate stage). A file written before
  worlds existed has none; its top-level numbers are shown under its ``world`` when it names one.
* Judges: ``reports/judges.json`` (``tools/judge.py``) maps an agent — ``rule``,
  ``warm-start`` or a training output (:data:`~dpwa_cli.layout.SEED_DIR_NAME`) — to ``{judge: {complete, success, ...}}``.
  A trained pair's judge columns average the seeds judged and say how many. The file is optional.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dpwa_cli.digests import MODEL_HASH
from dpwa_cli.errors import DpwaError
from dpwa_cli.layout import NAMED, RULE_AGENT, SEED_DIR_NAME, WARM_START, named
from dpwa_cli.report.aggregate import load_json_object
from dpwa_cli.report.tables import (
    BASELINES,
    DQN_FAMILY,
    NA,
    PPO_FAMILY,
    display_name,
    markdown_table,
    mean_std,
    transfer_pairs,
)

#: the worlds in column order (any other world follows, sorted)
WORLD_ORDER = ("paper", "convlab2")
WORLD_LABELS = {"paper": "paper's world (ConvLab-1 fork)", "convlab2": "ConvLab-2 world"}
#: (judge, metric, column label) in column order; any other judge gets a success column
JUDGE_COLUMNS = (("convlab1", "complete", "ConvLab-1 judge: complete"),
                 ("convlab1", "success", "ConvLab-1 judge: strict"),
                 ("convlab2", "success", "ConvLab-2 judge: success"))
#: judge agent names that stand for a baseline pair
JUDGE_AGENTS = {"rule": "rule", WARM_START: "supervised-warmup"}
#: a training output's path, anywhere (absolute or relative): groups pair and seed
_POLICY_AGENT = re.compile(r"(?:^|.*/)" + re.escape(SEED_DIR_NAME).replace("<pair>", r"([^/]+)")
                           .replace("<k>", r"(\d+)") + "/?")
#: the judges' results and an evaluation file, as the report names them
JUDGES_FILE = named(NAMED.judges)
EVAL_GLOB = named(NAMED.eval_metrics("*"))
NOT_JUDGED = "—"


# -------------------------------------------------------------------------------------- judges
def load_judges(path: str | Path) -> dict[str, dict[str, dict[str, Any]]]:
    """``reports/judges.json`` as agent -> judge -> metrics ({} when the file does not exist)."""
    data = load_json_object(path, "judge results")
    if data is None:
        return {}
    for agent, judges in data.items():
        if not isinstance(judges, Mapping):
            raise DpwaError(f"{path}: '{agent}' must map judge names to result objects")
        for judge, metrics in judges.items():
            if not isinstance(metrics, Mapping):
                raise DpwaError(f"{path}: '{agent}'.'{judge}' must be an object of metrics")
            for key in ("complete", "success"):
                v = metrics.get(key)
                if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)):
                    raise DpwaError(f"{path}: '{agent}'.'{judge}'.{key} must be a number or "
                                    f"null, got {v!r}")
    return data


#: what a judge entry of another model is reduced to (:func:`current_judges`): no numbers
STALE = {"stale": "its model_sha256 is not the hash of the model this report reads"}


def current_judges(judges: Mapping[str, Mapping[str, Mapping]],
                   hashes: Mapping[str, str | None]) -> dict[str, dict[str, Mapping]]:
    """The judge entries that score the models this report reads: an entry is kept when its
    ``model_sha256`` is ``hashes[agent]`` (the content hash of the agent's model now), and the
    rule policy's always (code, no model); any other entry (another run's model, one judged
    before hashes were recorded, an agent whose model is not found) becomes :data:`STALE`, so
    its row shows "not judged" and no claim tests it."""
    out: dict[str, dict[str, Mapping]] = {}
    for agent, results in judges.items():
        now = hashes.get(agent)
        out[agent] = {judge: entry if agent == RULE_AGENT or (
                          now is not None and entry.get(MODEL_HASH) == now) else STALE
                      for judge, entry in results.items()}
    return out


def stale_count(judges: Mapping[str, Mapping[str, Mapping]]) -> int:
    """How many (agent, judge) entries :func:`current_judges` left out."""
    return sum(entry is STALE for results in judges.values() for entry in results.values())


def judge_pair(agent: str) -> tuple[str, int | None]:
    """The report row a judge agent belongs to and its seed: a training output such as
    ``NAMED.seed_dir("dqn-human", 3)`` -> ("dqn-human", 3); ``rule`` -> ("rule", None); ``warm-start`` -> ("supervised-warmup", None);
    anything else is its own row."""
    m = _POLICY_AGENT.fullmatch(agent.strip())
    if m:
        return m.group(1), int(m.group(2))
    return JUDGE_AGENTS.get(agent, agent), None


def judge_values(judges: Mapping[str, Mapping]) -> dict[tuple[str, str, str], list[float]]:
    """(pair, judge, metric) -> the values of every judged agent of that row (seed order)."""
    found: dict[tuple[str, str, str], list[tuple[int, float]]] = {}
    for agent in sorted(judges):
        pair, seed = judge_pair(agent)
        for judge, metrics in judges[agent].items():
            for key in ("complete", "success"):
                v = metrics.get(key)
                if isinstance(v, int | float) and not isinstance(v, bool) and not math.isnan(v):
                    found.setdefault((pair, judge, key), []).append((seed or 0, float(v)))
    return {k: [v for _, v in sorted(vs)] for k, vs in found.items()}


def _judge_cell(values: Sequence[float] | None) -> str:
    if not values:
        return NOT_JUDGED
    m = sum(values) / len(values)
    s = math.sqrt(sum((v - m) ** 2 for v in values) / len(values))
    n = len(values)
    return f"{m:.3f} ± {s:.3f} ({n} seed{'s' * (n != 1)})"


def judge_columns(judges: Mapping[str, Mapping]) -> list[tuple[str, str, str]]:
    """The judge columns to show: the known ones a judge file has, then a success column for
    any other judge."""
    present = {j for results in judges.values() for j in results}
    cols = [c for c in JUDGE_COLUMNS if c[0] in present]
    cols += [(j, "success", f"{j} judge: success") for j in sorted(present - {"convlab1",
                                                                               "convlab2"})]
    return cols


# -------------------------------------------------------------------------------------- worlds
def world_entry(entry: Mapping[str, Any] | None, world: str) -> Mapping[str, Any] | None:
    """An eval file's numbers in ``world``: from ``worlds``, or the top level of a file without
    ``worlds`` whose ``world`` is this one; None otherwise."""
    if entry is None:
        return None
    worlds = entry.get("worlds")
    if isinstance(worlds, Mapping):
        w = worlds.get(world)
        return w if isinstance(w, Mapping) else None
    return entry if entry.get("world") == world else None


def worlds_of(evals: Mapping[str, Mapping]) -> list[str]:
    found = set()
    for entry in evals.values():
        worlds = entry.get("worlds")
        if isinstance(worlds, Mapping):
            found |= set(worlds)
        elif isinstance(entry.get("world"), str):
            found.add(entry["world"])
    return [w for w in WORLD_ORDER if w in found] + sorted(found - set(WORLD_ORDER))


def row_order(evals: Mapping[str, Mapping], extra: Sequence[str] = ()) -> list[str]:
    """Evaluated pairs (and judged rows) in the report's order: DQN family, PPO family,
    baselines, transfer runs, then any other, sorted."""
    names = set(evals) | set(extra)
    ordered = [p for p in (*DQN_FAMILY, *PPO_FAMILY, *BASELINES) if p in names]
    ordered += [p for p in transfer_pairs({p: {} for p in names}) if p not in ordered]
    return ordered + sorted(names - set(ordered))


def worlds_table(evals: Mapping[str, Mapping], judges: Mapping[str, Mapping]) -> str:
    """The section: one row per evaluated or judged policy, a success column per world and
    per judge column."""
    title = "Every policy in each world and under each judge"
    worlds = worlds_of(evals)
    jcols = judge_columns(judges)
    jvals = judge_values(judges)
    rows_for = row_order(evals, [pair for pair, _, _ in jvals])
    if not rows_for:
        return f"## {title}\n\nnot run: no `{EVAL_GLOB}` and no judge results yet.\n"
    header = ["agent", "pair", *(f"success, {WORLD_LABELS.get(w, w)}" for w in worlds),
              *(label for _, _, label in jcols)]
    rows = []
    for pair in rows_for:
        e = evals.get(pair)
        cells = [mean_std(world_entry(e, w), "success", 3) if e is not None else NA
                 for w in worlds]
        cells = [NA if c == "not run" else c for c in cells]
        rows.append([display_name(pair), f"`{pair}`", *cells,
                     *(_judge_cell(jvals.get((pair, j, k))) for j, k, _ in jcols)])
    notes = ["World columns: the evaluate stage's final evaluation of each seed's best checkpoint "
             "in each simulated world (mean ± std over seeds); training happened in the home "
             "world (`train.world`), whose numbers are the other tables'. "
             f"\"{NA}\": not evaluated in that world (an evaluation file written before "
             "per-world evaluation, with neither `worlds` nor `world`, shows it everywhere)."]
    if jcols:
        notes.append(f"Judge columns: `{JUDGES_FILE}` (`tools/judge.py`), the external "
                     "harnesses in `../shared/peer` running the paper's ConvLab-1 code and "
                     "ConvLab-2; mean ± std over the seeds judged (their count in brackets). "
                     "ConvLab-1's *complete* is what the paper reports as success, *strict* its "
                     f"strict evaluator. \"{NOT_JUDGED}\": not judged, or judged on another "
                     "model than this report's (an entry counts only where its `model_sha256` "
                     "is the content hash of the model judged here; "
                     f"{stale_count(judges)} such entr{'y' if stale_count(judges) == 1 else 'ies'}"
                     " left out). The judges draw their own "
                     "goals over all domains, so the transfer pairs (trained and evaluated on Hotel "
                     "goals here) meet goals they never trained on.")
    else:
        notes.append(f"No judge results (`{JUDGES_FILE}`, written by `tools/judge.py`) "
                     "yet: no judge columns.")
    body = markdown_table(header, rows)
    return f"## {title}\n\n{body}\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"

