"""The "Why dialogues fail" section of results.md: failure causes per pair and world, the worlds
side by side, success per goal domain, per-goal agreement across seeds, and the stacked-bar figure.

It reads each pair's per-dialogue table (``metrics/dialogues/<pair>.parquet``, as DataFrames the
pipeline loads) and checks it against the pair's eval file first: every seed's success rate in
the table must be the eval file's, to the last digit. The cause names and their precedence come
from the caller (``dpwa_cli.failures.causes.CAUSES``; docs/reference.md defines them).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.style
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dpwa_cli.atomic import atomic_path
from dpwa_cli.errors import DpwaError
from dpwa_cli.layout import NAMED, named
from dpwa_cli.report.tables import (
    BASELINES,
    DQN_FAMILY,
    PPO_FAMILY,
    display_name,
    markdown_table,
    transfer_pairs,
)

FIGURE_FILE = "failure_causes.png"
RULE = "rule"
CALL_OUTS = 5  # the largest differences between the worlds listed below the table
_TABLE = named(NAMED.dialogue_table("<pair>"))
_DPI = 120
_RC = {"font.size": 9, "svg.hashsalt": "dpwa"}


def ordered_pairs(names: Sequence[str]) -> list[str]:
    """``names`` in the report's table order (DQN family, PPO family, baselines, transfer, rest)."""
    order = [*DQN_FAMILY, *PPO_FAMILY, *BASELINES, *transfer_pairs(dict.fromkeys(names))]
    return [p for p in order if p in names] + sorted(p for p in names if p not in order)


def _worlds(df: pd.DataFrame) -> list[str]:
    return list(dict.fromkeys(df["world"]))  # evaluation order (the table's row order)


# -------------------------------------------------------------------------------- checks
def check_against_evals(dialogues: Mapping[str, pd.DataFrame], evals: Mapping[str, Mapping],
                        sources: Mapping[str, str]) -> None:
    """Every seed's success rate in each world of a pair's table equals its eval file's to the
    last digit the file stores, with the eval file's number of dialogues; DpwaError naming the
    table if not."""
    for pair, df in dialogues.items():
        entry = evals.get(pair) or {}
        worlds = entry.get("worlds") if isinstance(entry.get("worlds"), Mapping) else {}
        where = sources.get(pair, pair)
        if set(_worlds(df)) != set(worlds):
            raise DpwaError(f"{where}: worlds {sorted(set(_worlds(df)))} differ from the eval "
                            f"file's {sorted(worlds)} (a stale table: re-run its evaluate stage)")
        for world, w in worlds.items():
            per_seed = (w or {}).get("per_seed") or {}
            rows = df[df["world"] == world]
            seeds = sorted({int(s) for s in rows["seed"]})
            if seeds != sorted(int(s) for s in per_seed):
                raise DpwaError(f"{where}: {world} seeds {seeds} differ from the eval file's "
                                f"{sorted(int(s) for s in per_seed)} (re-run its evaluate stage)")
            for seed in seeds:
                won = rows.loc[rows["seed"] == seed, "success"]
                ours = int(won.sum()) / len(won)
                theirs = (per_seed.get(str(seed)) or {}).get("success")
                # the eval file stores 6 decimals (dpwa_cli/metrics.py): its last digit
                if len(won) != entry.get("dialogues") or not isinstance(theirs, int | float) \
                        or round(ours, 6) != round(theirs, 6):
                    raise DpwaError(
                        f"{where}: seed {seed} in {world}: {len(won)} dialogues, success "
                        f"{ours!r}; the eval file says {entry.get('dialogues')} and {theirs!r} "
                        "(a stale table: re-run its evaluate stage)")


# ------------------------------------------------------------------------------ summaries
def cause_summary(df: pd.DataFrame, causes: Sequence[str]) -> dict[str, dict[str, Any]]:
    """world -> dialogues, success, failure rate and each primary cause's share of the failed
    dialogues (shares sum to 1 when anything failed) and of all dialogues."""
    out = {}
    for world in _worlds(df):
        rows = df[df["world"] == world]
        n, failed = len(rows), int((~rows["success"]).sum())
        counts = rows["cause"].value_counts()
        out[world] = {
            "dialogues": n, "success": int(rows["success"].sum()) / n, "failure_rate": failed / n,
            "shares": {c: int(counts.get(c, 0)) / failed for c in causes} if failed else {},
            "rates": {c: int(counts.get(c, 0)) / n for c in causes},
        }
    return out


def agreement(df: pd.DataFrame, rule: pd.DataFrame | None) -> dict[str, dict[str, Any]]:
    """world -> the share of goals every seed solves, none solves, some solve; and, when the rule
    policy played the same goals (the same domains goal by goal), how many of the goals it solved
    no seed of the pair solves and how many a seed fails on average."""
    out = {}
    for world in _worlds(df):
        rows = df[df["world"] == world]
        by_goal = rows.groupby("goal")["success"]
        solved, seeds = by_goal.sum(), by_goal.size()
        goals = len(solved)
        entry: dict[str, Any] = {
            "goals": goals, "seeds": int(seeds.max()),
            "all": float((solved == seeds).sum()) / goals,
            "none": float((solved == 0).sum()) / goals,
        }
        entry["some"] = 1.0 - entry["all"] - entry["none"]
        entry["rule_solved"] = entry["pair_fails"] = entry["seed_fails"] = None
        base = rule[rule["world"] == world] if rule is not None else None
        if base is not None and _same_goals(rows, base):
            won = set(base.loc[base["success"], "goal"])
            entry["rule_solved"] = len(won)
            entry["pair_fails"] = int(sum(1 for g in won if solved.get(g, 0) == 0))
            fails = rows[rows["goal"].isin(won) & ~rows["success"]].groupby("seed").size()
            entry["seed_fails"] = float(fails.reindex(sorted(set(rows["seed"])), fill_value=0)
                                        .mean())
        out[world] = entry
    return out


def _same_goals(rows: pd.DataFrame, base: pd.DataFrame) -> bool:
    """Whether two tables of one world played the same goals (equal domains goal by goal)."""
    mine = rows.drop_duplicates("goal").set_index("goal")["domains"].map(tuple)
    theirs = base.drop_duplicates("goal").set_index("goal")["domains"].map(tuple)
    return len(mine) == len(theirs) and mine.sort_index().equals(theirs.sort_index())


def domain_success(df: pd.DataFrame) -> dict[str, dict[str, tuple[float, int]]]:
    """world -> goal domain -> (success rate of the dialogues whose goal has it, their number)."""
    out = {}
    for world in _worlds(df):
        rows = df[df["world"] == world].explode("domains")
        grouped = rows.groupby("domains")["success"]
        out[world] = {d: (float(s.mean()), int(len(s))) for d, s in sorted(grouped)}
    return out


def summary(dialogues: Mapping[str, pd.DataFrame], causes: Sequence[str]) -> dict[str, Any]:
    """pair -> world -> failure rate and primary-cause shares (for reports/metrics.json)."""
    return {pair: {w: {"failure_rate": s["failure_rate"],
                       "shares": {c: v for c, v in s["shares"].items() if v}}
                   for w, s in cause_summary(dialogues[pair], causes).items()}
            for pair in ordered_pairs(list(dialogues))}


# -------------------------------------------------------------------------------- section
def _f(v: float | None, digits: int = 3) -> str:
    return "—" if v is None else f"{v:.{digits}f}"


def section(dialogues: Mapping[str, pd.DataFrame], evals: Mapping[str, Mapping],
            causes: Sequence[str], figure: str | None) -> str:
    """The whole "Why dialogues fail" section (``figure``: the stacked-bar file, if written)."""
    title = "## Why dialogues fail"
    missing = [p for p in ordered_pairs(list(evals)) if p not in dialogues]
    if not dialogues:
        return (f"{title}\n\nno per-dialogue table (`{_TABLE}`) yet: re-run the evaluate and "
                "baseline stages.\n")
    pairs = ordered_pairs(list(dialogues))
    summaries = {p: cause_summary(dialogues[p], causes) for p in pairs}
    used = [c for c in causes if any(s["shares"].get(c) for w in summaries.values()
                                     for s in w.values())]
    out = [title, "",
           f"Every final-evaluation dialogue is a row of `{_TABLE}` (seed, world, goal, its "
           "domains, the verdict and its causes); each seed's success rate there is its eval "
           "file's, to the last digit (checked when this report is made). A failed dialogue's "
           "*primary* cause is the first that applies in the precedence of docs/reference.md "
           "(\"Why dialogues fail\"); the shares below are of the failed dialogues, so each row's "
           "sum to 1. `dpwa failures --agent <agent> --reward <reward> [--world <world>]` prints "
           "one pair's table and, with `--show <k>`, its k-th failed dialogue act by act.", ""]
    header = ["agent", "pair", "world", "dialogues", "failure rate", *used]
    rows = []
    for p in pairs:
        for world, s in summaries[p].items():
            rows.append([display_name(p), f"`{p}`", world, str(s["dialogues"]),
                         _f(s["failure_rate"]), *(_f(s["shares"].get(c)) if s["shares"] else "—"
                                                  for c in used)])
    out += ["### Primary causes (share of the failed dialogues)", "",
            markdown_table(header, rows), ""]
    never = [c for c in causes if c not in used]
    if never:
        out += [f"- Never a primary cause in this run: {', '.join(never)}.", ""]
    if missing:
        out += [f"- No per-dialogue table: {', '.join(f'`{p}`' for p in missing)} (evaluated "
                "before the tables existed: re-run their evaluate stage).", ""]
    out += _worlds_side_by_side(pairs, summaries, causes)
    if figure:
        out += [f"![Primary causes of failure per pair and world](figures/{figure})", ""]
    out += _domains(pairs, dialogues)
    out += _agreement(pairs, dialogues)
    return "\n".join(out).rstrip("\n") + "\n"


def _worlds_side_by_side(pairs: Sequence[str], summaries: Mapping[str, Mapping],
                         causes: Sequence[str]) -> list[str]:
    worlds = list(dict.fromkeys(w for p in pairs for w in summaries[p]))
    if len(worlds) < 2:
        return []
    a, b = worlds[0], worlds[1]
    header = ["agent", "pair", f"failure rate ({a})", f"failure rate ({b})", "difference",
              "cause that moves most (share of all dialogues)"]
    rows, moves = [], []
    for p in pairs:
        s = summaries[p]
        if a not in s or b not in s:
            continue
        diffs = [(s[b]["rates"][c] - s[a]["rates"][c], c) for c in causes]
        d, c = max(diffs, key=lambda x: (abs(x[0]), -causes.index(x[1])))
        moves += [(abs(dd), p, cc, s[a]["rates"][cc], s[b]["rates"][cc]) for dd, cc in diffs if dd]
        cell = f"{c}: {s[a]['rates'][c]:.3f} → {s[b]['rates'][c]:.3f}" if d else "none"
        rows.append([display_name(p), f"`{p}`", _f(s[a]["failure_rate"]),
                     _f(s[b]["failure_rate"]),
                     f"{s[b]['failure_rate'] - s[a]['failure_rate']:+.3f}", cell])
    out = [f"### The worlds side by side ({a} and {b})", "", markdown_table(header, rows), ""]
    moves.sort(key=lambda m: (-m[0], pairs.index(m[1]), causes.index(m[2])))
    if moves:
        out.append(f"The largest differences between the worlds (share of all dialogues whose "
                   f"primary cause it is, {a} → {b}):")
        out.append("")
        out += [f"- `{p}`: {c} {x:.3f} → {y:.3f} ({y - x:+.3f})"
                for _, p, c, x, y in moves[:CALL_OUTS]]
        out.append("")
    return out


def _domains(pairs: Sequence[str], dialogues: Mapping[str, pd.DataFrame]) -> list[str]:
    per = {p: domain_success(dialogues[p]) for p in pairs}
    domains = sorted({d for p in pairs for w in per[p].values() for d in w})
    header = ["agent", "pair", "world", *domains]
    rows = []
    for p in pairs:
        for world, by_domain in per[p].items():
            rows.append([display_name(p), f"`{p}`", world,
                         *(f"{by_domain[d][0]:.3f} ({by_domain[d][1]})" if d in by_domain
                           else "—" for d in domains)])
    return ["### Success per goal domain", "",
            "Success rate of the dialogues whose goal includes the domain (their number, over "
            "every seed); a multi-domain goal counts in each of its domains.", "",
            markdown_table(header, rows), ""]


def _agreement(pairs: Sequence[str], dialogues: Mapping[str, pd.DataFrame]) -> list[str]:
    rule = dialogues.get(RULE)
    header = ["agent", "pair", "world", "goals", "seeds", "every seed solves", "no seed solves",
              "some seeds solve", "rule-solved goals no seed solves",
              "rule-solved goals a seed fails (mean)"]
    rows = []
    for p in pairs:
        if p == RULE:
            continue
        for world, a in agreement(dialogues[p], rule).items():
            lost = ("—" if a["pair_fails"] is None else
                    f"{a['pair_fails']} of {a['rule_solved']}")
            rows.append([display_name(p), f"`{p}`", world, str(a["goals"]), str(a["seeds"]),
                         _f(a["all"]), _f(a["none"]), _f(a["some"]), lost,
                         _f(a["seed_fails"], 1)])
    return ["### Per-goal agreement across seeds", "",
            "Every seed of a pair plays the same goals in each world: the share of goals all its "
            "seeds solve, none solves and some solve; and of the goals the rule policy solves, "
            "how many no seed of the pair solves, and how many one seed fails on average (\"—\": "
            "not the rule policy's goals, as for the transfer pairs' Hotel goals).", "",
            markdown_table(header, rows), ""]


# --------------------------------------------------------------------------------- figure
def write_figure(out_dir: str | Path, dialogues: Mapping[str, pd.DataFrame],
                 causes: Sequence[str]) -> str | None:
    """The stacked bars of each pair's primary-cause shares, a panel per world; the file name,
    or None when nothing failed anywhere. Deterministic bytes (fixed size, no software tag)."""
    pairs = ordered_pairs(list(dialogues))
    summaries = {p: cause_summary(dialogues[p], causes) for p in pairs}
    worlds = list(dict.fromkeys(w for p in pairs for w in summaries[p]))
    if not any(s["shares"] for p in pairs for s in summaries[p].values()):
        return None
    with matplotlib.style.context("default"), matplotlib.rc_context(_RC):
        fig = Figure(figsize=(4.2 * len(worlds) + 2.4, 0.32 * len(pairs) + 1.6), dpi=_DPI,
                     layout="constrained")
        FigureCanvasAgg(fig)
        cmap = matplotlib.colormaps["tab10"]
        axes = fig.subplots(1, len(worlds), sharey=True, squeeze=False)[0]
        for ax, world in zip(axes, worlds, strict=True):
            labels = [display_name(p) for p in pairs]
            left = [0.0] * len(pairs)
            for i, c in enumerate(causes):
                widths = [summaries[p].get(world, {}).get("shares", {}).get(c, 0.0)
                          for p in pairs]
                ax.barh(range(len(pairs)), widths, left=left, color=cmap(i % 10),
                        label=c if world == worlds[0] else None, height=0.7)
                left = [x + w for x, w in zip(left, widths, strict=True)]
            for y, p in enumerate(pairs):
                rate = summaries[p].get(world, {}).get("failure_rate")
                if rate is not None:
                    ax.text(1.01, y, f"{rate:.2f}", va="center", fontsize=7)
            ax.set_yticks(range(len(pairs)), labels)
            ax.set_xlim(0, 1.12)
            ax.set_title(f"{world} world (right: failure rate)")
            ax.set_xlabel("share of the failed dialogues")
        axes[0].invert_yaxis()  # the axes share y: the table's order, top down
        fig.legend(loc="outside right upper", fontsize=7, frameon=False)
        fig.suptitle("Why dialogues fail: primary cause per pair")
        path = Path(out_dir) / FIGURE_FILE
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=_DPI, metadata={"Software": None})
    return FIGURE_FILE
