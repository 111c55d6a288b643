"""The Markdown tables of ``reports/results.md`` and the terminal table of ``dpwa report``.

Every number in our columns comes from a pipeline output (``metrics/eval``, ``metrics/reward``,
``metrics/data.json``); the paper's numbers appear only in columns labelled "paper". A pair with
no evaluation file is listed as "not run".
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from rich.table import Table

from dpwa_cli.layout import NAMED, PAIR_ROWS, TRANSFER_PREFIX, named
from dpwa_cli.report import flags, intervals, paper
from dpwa_cli.report.aggregate import value

NOT_RUN = "not run"
NA = "n/a"  # evaluated, but the value is null
#: a pair's evaluation file, as the report names it: ``metrics/eval/<pair>.json``
EVAL_FILE = named(NAMED.eval_metrics("<pair>"))


@dataclass(frozen=True)
class ReportContext:
    """What the report states besides the numbers: the git revision and params.yaml's profile."""

    git_rev: str = "unknown"
    profile: str = "paper"
    split_map: str = "paper"
    flags: Mapping[str, str] = field(default_factory=dict)  # pair -> its curve's flags (flags.py)
    machine: str = ""  # the machine the run's numbers come from, in one line ("": not recorded)
    #: pair -> the first frames its mean curve reaches 0.5 and 0.8 success (intervals.reach_of)
    reach: Mapping[str, tuple[int | None, ...]] = field(default_factory=dict)


#: the DQN family in the row order of the paper's Table 1
DQN_FAMILY = tuple(paper.TABLE1)
#: the paper code's reading of WDQN (rule-policy experts, docs/paper-code.md §6.4): each pair
#: and the Table 1 row (the paper's text's reading) it is the counterpart of
RULE_EXPERT_PAIRS = {"wdqn-keep-rule-human": "wdqn-keep-human",
                     "wdqn-keep-rule-gan-ae": "wdqn-keep-gan-ae",
                     "wdqn-rule-human": "wdqn-human", "wdqn-rule-gan-ae": "wdqn-gan-ae"}
PPO_FAMILY = ("supervised-warmup", "ppo-human", "ppo-gan-vae", "gail-adv", "airl-adv",
              "supervised-tf")
BASELINES = ("rule", "random")
#: transfer runs in the paper's order (Fig. 4); any other transfer-* run follows, sorted
#: (the domain-free no-Hotel reward, the intervention of docs/runs.md, last)
TRANSFER_ORDER = ("transfer-dqn-human", "transfer-dqn-gan-vae", "transfer-dqn-gan-vae-nohotel",
                  "transfer-dqn-gan-vae-full-factored", "transfer-dqn-gan-vae-nohotel-nodomain")

#: the report's name of each pair (its pairs.yaml title), baseline and ad-hoc pair
NAMES = {
    "dqn-gan-vae-nohotel": "DQN_new(GAN-VAE + NoHotel)",
    "dqn-gan-vae-full-factored": "DQN_new(GAN-VAE + FullDomain)",
    "supervised-warmup": "Supervised warm-up (PPO start)",
    "rule": "Rule policy",
    "random": "Random policy",
    **{name: row.title for name, row in PAIR_ROWS.items()},
}

TURNS_NOTE = ("The paper does not define its \"average turn\" (system turns only, or user + system "
              "turns); our *avg turns* counts user + system turns of a dialogue (the user's opening "
              "and closing acts included) and *system actions* counts system turns only, so neither "
              "is guaranteed to measure what the paper's column does.")
PAPER_TURN_HEADER = "avg turn (system actions + 1, ours)"
PAPER_TURN_NOTE = ("*system actions + 1*: the paper's code counts a dialogue's turns as its "
                   "system actions plus one (docs/paper-code.md §6.5), so this column, not *avg "
                   "turns*, is the one that compares with the paper's *avg turn*.")


def paper_turn(entry: Mapping[str, Any] | None) -> str:
    """Mean system actions + 1 (the paper code's turn count; + 1 leaves the std unchanged)."""
    if entry is None:
        return NOT_RUN
    m = value(entry, "system_actions", "mean")
    if m is None:
        return NA
    s = value(entry, "system_actions", "std")
    return f"{m + 1:.2f}" if s is None else f"{m + 1:.2f} ± {s:.2f}"


def display_name(pair: str) -> str:
    return NAMES.get(pair, pair)


# ------------------------------------------------------------------- best-checkpoint frames
FRAME_HEADER = "best checkpoint frame (mean over seeds)"
FRAME_NOTE = ("*best checkpoint frame*: the training frame of the checkpoint each seed's final "
              "evaluation used (the best learning-curve evaluation), averaged over seeds. "
              + flags.NOTE)


def best_frames(entry: Mapping[str, Any] | None) -> list[float]:
    """The best checkpoint's frame of every seed with one (``per_seed[seed]["frames"]``)."""
    per_seed = (entry or {}).get("per_seed")
    if not isinstance(per_seed, Mapping):
        return []
    return [float(m["frames"]) for m in per_seed.values()
            if isinstance(m, Mapping) and isinstance(m.get("frames"), int | float)
            and not isinstance(m.get("frames"), bool)]


def frame_cell(entry: Mapping[str, Any] | None) -> str:
    """The mean best-checkpoint frame, "not run", or "n/a" (no seed recorded a frame)."""
    if entry is None:
        return NOT_RUN
    frames = best_frames(entry)
    return f"{sum(frames) / len(frames):.0f}" if frames else NA


def flag_cell(pair: str, ctx: ReportContext) -> str:
    """The pair's curve flags (flags.py), or empty."""
    return ctx.flags.get(pair, "")


# ---------------------------------------------------------------------------------- formatting
def mean_std(entry: Mapping[str, Any] | None, key: str, digits: int) -> str:
    """``"0.870 ± 0.012"``; the mean alone when the std is null; "not run" / "n/a"."""
    if entry is None:
        return NOT_RUN
    m = value(entry, key, "mean")
    if m is None:
        return NA
    s = value(entry, key, "std")
    return f"{m:.{digits}f}" if s is None else f"{m:.{digits}f} ± {s:.{digits}f}"


def number(v: Any, digits: int = 3) -> str:
    if v is None or isinstance(v, bool) or not isinstance(v, int | float):
        return NA if v is None else str(v)
    if isinstance(v, float) and math.isnan(v):
        return NA
    return str(v) if isinstance(v, int) else f"{v:.{digits}f}"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    out = [line(header), "|" + "|".join("---" for _ in header) + "|"]
    out.extend(line(r) for r in rows)
    return "\n".join(out)


def _seeds_text(seeds: Any) -> str:
    if isinstance(seeds, list):
        return f"{len(seeds)} ({', '.join(str(s) for s in seeds)})"
    return NA if seeds is None else str(seeds)


def _setting(entries: Mapping[str, Mapping[str, Any]], key: str, fmt=str) -> str:
    """One setting over the evaluated rows: a single value, or each value with its pairs."""
    groups: dict[str, list[str]] = {}
    for pair, entry in entries.items():
        groups.setdefault(fmt(entry.get(key)) if entry.get(key) is not None else NA, []).append(pair)
    if len(groups) == 1:
        return next(iter(groups))
    return "; ".join(f"{v} ({', '.join(p)})" for v, p in groups.items())


def settings_line(entries: Mapping[str, Mapping[str, Any] | None], ctx: ReportContext) -> str:
    """Frames, seeds, evaluation dialogues, profile, split map and git revision of a table."""
    done = {p: e for p, e in entries.items() if e is not None}
    rev = f"git revision: {ctx.git_rev}"
    if not done:
        return (f"no pair of this table evaluated yet · profile: {ctx.profile} · split map: "
                f"{ctx.split_map} (params.yaml) · {rev}")
    parts = [f"frames: {_setting(done, 'frames')}",
             f"seeds: {_setting(done, 'seeds', _seeds_text)}",
             f"evaluation dialogues: {_setting(done, 'dialogues')}"]
    for key, label, current in (("profile", "profile", ctx.profile),
                                ("split_map", "split map", ctx.split_map)):
        text = _setting(done, key)
        if {str(e.get(key)) for e in done.values()} != {current}:
            text += f" (params.yaml now: {current})"
        parts.append(f"{label}: {text}")
    parts.append(rev)
    return " · ".join(parts)


def _section(title: str, entries: Mapping[str, Mapping | None], ctx: ReportContext, table: str,
             notes: Sequence[str] = ()) -> str:
    out = [f"## {title}", "", f"*{settings_line(entries, ctx)}*", "", table]
    if notes:
        out += [""] + [f"- {n}" for n in notes]
    return "\n".join(out) + "\n"


# -------------------------------------------------------------------------------------- tables
def table1(evals: Mapping[str, Mapping], ctx: ReportContext) -> str:
    """Table 1 (DQN family) in the paper's row order, ours next to the paper's."""
    entries = {p: evals.get(p) for p in DQN_FAMILY}
    rows = [_dqn_row(pair, e, pair, ctx) for pair, e in entries.items()]
    notes = ["*paper* columns: Table 1 of Li et al. (2020), 500k frames, 8 seeds, best checkpoint; "
             f"*ours*: mean ± std over seeds of the evaluate stage (`{EVAL_FILE}`).",
             TURNS_NOTE, PAPER_TURN_NOTE, FRAME_NOTE,
             "success is the strict success rate (README glossary).", intervals.INTERVAL_NOTE]
    return _section("Table 1: DQN family", entries, ctx, markdown_table(DQN_HEADER, rows), notes)


DQN_HEADER = ["agent", "pair", "success (ours, mean ± std)", "avg turns (user+system, ours)",
              "system actions (ours)", FRAME_HEADER, "flag", "success (paper)",
              PAPER_TURN_HEADER, "avg turn (paper)",
              *intervals.interval_header(intervals.FAMILY_MEANS), *intervals.REACH_HEADER]


def _dqn_row(pair: str, e: Mapping[str, Any] | None, paper_row: str,
             ctx: ReportContext) -> list[str]:
    """One DQN-family row of :data:`DQN_HEADER`, quoting the paper's Table 1 row ``paper_row``."""
    success, turns = paper.TABLE1[paper_row]
    return [display_name(pair), f"`{pair}`", mean_std(e, "success", 3), mean_std(e, "turns", 2),
            mean_std(e, "system_actions", 2), frame_cell(e), flag_cell(pair, ctx),
            f"{success:.3f}", paper_turn(e), f"{turns:.3f}",
            *intervals.interval_cells(e, intervals.FAMILY_MEANS, NOT_RUN),
            *intervals.reach_cells(pair, e, ctx.reach, NOT_RUN)]


def rule_expert_table(evals: Mapping[str, Mapping], ctx: ReportContext) -> str:
    """WDQN and WDQN-keep with rule-policy experts (the paper code's reading), beside the paper's
    Table 1 rows of the same agents (whose text's reading is Table 1's corpus rows)."""
    entries = {p: evals.get(p) for p in RULE_EXPERT_PAIRS}
    rows = [_dqn_row(p, e, RULE_EXPERT_PAIRS[p], ctx) for p, e in entries.items()]
    notes = ["The paper's text fills WDQN's expert memory with the training set's human "
             "state–action pairs (Table 1's rows above); the paper's code fills it with "
             "rule-policy episodes played in the simulator, samples it 1:1 beside the agent's own "
             "memory and copies the target net every 1000 frames (params `paper_code`, "
             "docs/paper-code.md §6.4). These rows are that reading; the *paper* columns quote "
             "Table 1's row of the same agent.", PAPER_TURN_NOTE, FRAME_NOTE]
    return _section("WDQN with rule-policy experts (the paper code's reading)", entries, ctx,
                    markdown_table(DQN_HEADER, rows), notes)


def ppo_table(evals: Mapping[str, Mapping], ctx: ReportContext) -> str:
    entries = {p: evals.get(p) for p in PPO_FAMILY}
    header = ["agent", "pair", "success (ours, mean ± std)", "avg turns (user+system, ours)",
              "system actions (ours)", FRAME_HEADER, "flag", "success (paper, §5.2 text)",
              *intervals.interval_header(intervals.FAMILY_MEANS), *intervals.REACH_HEADER]
    rows = [[display_name(p), f"`{p}`", mean_std(e, "success", 3), mean_std(e, "turns", 2),
             mean_std(e, "system_actions", 2), frame_cell(e), flag_cell(p, ctx),
             paper.PPO_TEXT.get(p, "—"),
             *intervals.interval_cells(e, intervals.FAMILY_MEANS, NOT_RUN),
             *intervals.reach_cells(p, e, ctx.reach, NOT_RUN)]
            for p, e in entries.items()]
    notes = ["*paper* column: approximate values from the text of §5.2 (the paper gives them "
             "only as curves, Fig. 3); the warm-up row is the supervised policy every PPO-family "
             "agent starts from (not trained: no checkpoint frame).", TURNS_NOTE, FRAME_NOTE,
             intervals.INTERVAL_NOTE]
    return _section("PPO family", entries, ctx, markdown_table(header, rows), notes)


_FULL_COLUMNS = (("success", "success", 3), ("complete", "complete", 3),
                 ("inform_f1", "inform F1", 3), ("book_rate", "book rate", 3),
                 ("turns", "avg turns (user+system)", 2), ("system_actions", "system actions", 2))


def _full_rows(entries: Mapping[str, Mapping | None]) -> list[list[str]]:
    return [[display_name(p), f"`{p}`", *(mean_std(e, k, d) for k, _, d in _FULL_COLUMNS)]
            for p, e in entries.items()]


def baselines_table(evals: Mapping[str, Mapping], ctx: ReportContext) -> str:
    entries = {p: evals.get(p) for p in BASELINES}
    header = ["policy", "pair", *(label for _, label, _ in _FULL_COLUMNS)]
    notes = ["The paper reports no rule or random baseline; these are our simulator's reference "
             "points (mean ± std over the evaluation seeds)."]
    return _section("Baselines", entries, ctx, markdown_table(header, _full_rows(entries)), notes)


def transfer_pairs(evals: Mapping[str, Mapping]) -> list[str]:
    found = [p for p in evals if p.startswith(TRANSFER_PREFIX)]
    return [p for p in TRANSFER_ORDER if p in found] + sorted(p for p in found
                                                              if p not in TRANSFER_ORDER)


def transfer_table(evals: Mapping[str, Mapping], ctx: ReportContext) -> str:
    pairs = transfer_pairs(evals)
    title = "Transfer to the Hotel domain (§5.3)"
    if not pairs:
        return (f"## {title}\n\n*{settings_line({}, ctx)}*\n\n{NOT_RUN}: no "
                f"`{named(NAMED.eval_metrics(TRANSFER_PREFIX + '*'))}` exists yet.\n")
    entries = {p: evals[p] for p in pairs}
    header = ["agent", "pair", "reward model", "success (ours, mean ± std)", "complete (ours)",
              "book rate (ours)", "avg turns (user+system, ours)", FRAME_HEADER, "flag",
              "paper (§5.3 / Fig. 4, qualitative)",
              *intervals.interval_header(intervals.TRANSFER_MEANS)]
    rows = []
    for p, e in entries.items():
        base = p[len(TRANSFER_PREFIX):]
        rows.append([display_name(p), f"`{p}`", str(e.get("reward") or NA),
                     mean_std(e, "success", 3), mean_std(e, "complete", 3),
                     mean_std(e, "book_rate", 3), mean_std(e, "turns", 2), frame_cell(e),
                     flag_cell(p, ctx), paper.TRANSFER_TEXT.get(base, "—"),
                     *intervals.interval_cells(e, intervals.TRANSFER_MEANS, NOT_RUN)])
    notes = ["Trained and evaluated on Hotel goals; `gan-vae-nohotel` never saw a Hotel dialogue, "
             "`*-factored` / `-nohotel` reward models read actions as domain ⊕ intent ⊕ slot "
             "(DQN_new), `gan-vae` reads one-hot actions (DQN_ori); `gan-vae-nohotel-nodomain` is "
             "`gan-vae-nohotel` reading intent ⊕ slot only (no domain bits: the intervention on "
             "the transfer diagnosis's cause, not in the paper). The paper gives no numbers "
             "for this study, only the ordering its *paper* column quotes.", FRAME_NOTE,
             intervals.INTERVAL_NOTE]
    return _section(title, entries, ctx, markdown_table(header, rows), notes)


def other_table(evals: Mapping[str, Mapping], ctx: ReportContext) -> str:
    """Evaluated pairs no other table lists (so that nothing evaluated is silently dropped)."""
    listed = (set(DQN_FAMILY) | set(RULE_EXPERT_PAIRS) | set(PPO_FAMILY) | set(BASELINES)
              | set(transfer_pairs(evals)))
    entries = {p: e for p, e in evals.items() if p not in listed}
    if not entries:
        return ""
    header = ["agent", "pair", *(label for _, label, _ in _FULL_COLUMNS), FRAME_HEADER, "flag"]
    rows = [[*r, frame_cell(e), flag_cell(p, ctx)]
            for r, (p, e) in zip(_full_rows(entries), entries.items(), strict=True)]
    return _section("Other evaluated pairs", entries, ctx, markdown_table(header, rows),
                    [FRAME_NOTE])


def reward_table(reward: Mapping[str, Mapping], ctx: ReportContext) -> str:
    title = "Reward models (validation split)"
    line = f"*profile: {ctx.profile} · split map: {ctx.split_map} · git revision: {ctx.git_rev}*"
    if not reward:
        return f"## {title}\n\n{line}\n\n{NOT_RUN}: no `{named(NAMED.reward_metrics('*'))}` exists yet.\n"
    header = ["model", "encoder", "actions", "negatives (gen/swap/hist)", "epochs", "train pairs",
              "AUC human vs swapped", "AUC human vs generated", "AUC (hotel)", "D human",
              "D swapped", "D generated", "D human (hotel)", "D human (paper)"]
    rows = []
    for name, m in reward.items():
        rows.append([f"`{name}`", str(m.get("encoder", NA)), str(m.get("action_repr", NA)),
                     _mix(m), number(m.get("epochs")), number(m.get("n_train")),
                     number(m.get("auc_val")), number(m.get("auc_val_generated")),
                     number(m.get("auc_val_hotel")),
                     number(m.get("d_real_val")), number(m.get("d_swapped_val")),
                     number(m.get("d_fake_val")), number(m.get("d_real_val_hotel")),
                     f"≈ {paper.HUMAN_VAL_D:.2f}" if name == "gan-vae-full" else "—"])
    notes = ["D = mean discriminator output on validation pairs: human (state, action), the same "
             "states with a swapped action, and the auxiliary generator's pairs (fresh samples); "
             "the AUCs separate human validation pairs from each kind of negative. Neither is "
             "the training loss: the negatives' mix (shares of generator, action-swapped and "
             "history-buffer negatives in each discriminator batch) is a setting, and the "
             "default, generator-led mix was not tuned on either AUC.",
             "*paper* column: mean r_GAN-VAE output on human validation dialogues (§5.1)."]
    body = markdown_table(header, rows)
    return f"## {title}\n\n{line}\n\n{body}\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def pretrain_table(pretrain: Mapping[str, Any] | None, ctx: ReportContext) -> str:
    """The warm start and the GAIL/AIRL discriminators' pre-training (``metrics/pretrain.json``)."""
    title = "Warm start and discriminator pre-training"
    if pretrain is None:
        return f"## {title}\n\n{NOT_RUN}: `{named(NAMED.pretrain_metrics)}` does not exist yet.\n"
    sim = pretrain.get("policy_sim") if isinstance(pretrain.get("policy_sim"), Mapping) else {}
    fit = pretrain.get("policy") if isinstance(pretrain.get("policy"), Mapping) else {}
    line = (f"*warm start (behaviour cloning): val accuracy {number(fit.get('val_accuracy'))}, "
            f"simulated success {number(sim.get('success'))} (paper ≈ 0.33) · profile: "
            f"{ctx.profile} · git revision: {ctx.git_rev}*")
    header = ["discriminator", "negatives", "steps (best)", "D human (train)", "D policy (train)",
              "D human (held out)", "D policy (held out)", "AUC (held out)", "target AUC"]
    rows = []
    for kind in ("gail", "airl"):
        m = pretrain.get(kind)
        if not isinstance(m, Mapping):
            continue
        steps = f"{number(m.get('steps'), 0)} ({number(m.get('best_step'), 0)})"
        rows.append([f"`{kind}`", str(m.get("negatives", "human_states")), steps,
                     number(m.get("d_human")), number(m.get("d_policy")),
                     number(m.get("d_human_val")), number(m.get("d_policy_val")),
                     number(m.get("auc_val")), number(m.get("target_auc"))])
    notes = ["Human pairs (label 1) against the warm start's pairs (label 0): `rollouts` = its own "
             "simulated dialogues (what the discriminator meets during RL), `human_states` = its "
             "actions on the human states (the former scheme, which cannot separate a "
             "behaviour-cloned policy from the humans it copies). Held out: the validation split "
             "against rollouts on other goals; training keeps the best held-out AUC."]
    body = markdown_table(header, rows)
    return f"## {title}\n\n{line}\n\n{body}\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


_DATA_COLUMNS = (("dialogues", "dialogues", 0), ("system_turns", "system turns", 0),
                 ("rows", "rows", 0), ("empty_system_acts", "empty system acts", 0),
                 ("dst_joint_accuracy", "DST joint acc.", 3),
                 ("dst_slot_accuracy", "DST slot acc.", 3),
                 ("mapped_exact", "mapped exact", 3), ("mapped_subset", "mapped subset", 3),
                 ("mapped_nearest", "mapped nearest", 3),
                 ("distinct_actions", "distinct actions", 0))


def data_table(data: Mapping[str, Any] | None, ctx: ReportContext) -> str:
    title = "Data coverage"
    if data is None:
        return f"## {title}\n\n{NOT_RUN}: `{named(NAMED.data_metrics)}` does not exist yet.\n"
    vocab = data.get("vocab") or {}
    line = (f"*split map: {data.get('split_map', NA)} · vocabulary: {number(vocab.get('size'))} "
            f"actions (recipe {vocab.get('recipe', NA)}, counts {vocab.get('counts', NA)}) · "
            f"profile: {ctx.profile} · git revision: {ctx.git_rev}*")
    header = ["split", *(label for _, label, _ in _DATA_COLUMNS)]
    rows = []
    for split in ("train", "val", "test"):
        m = data.get(split)
        if isinstance(m, Mapping):
            rows.append([split, *(number(m.get(k), d) for k, _, d in _DATA_COLUMNS)])
    notes = ["mapped exact / subset / nearest: share of system acts equal to a vocabulary action, "
             "covered by a larger one, or mapped to the nearest one."]
    body = markdown_table(header, rows)
    return f"## {title}\n\n{line}\n\n{body}\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def _mix(m: Mapping[str, Any]) -> str:
    """The negatives' shares a reward model was trained with (its ``config``), when recorded."""
    cfg = m.get("config") if isinstance(m.get("config"), Mapping) else m
    shares = [cfg.get(k) for k in ("neg_generated", "neg_swapped", "neg_history")]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in shares):
        return NA
    return "/".join(f"{v:g}" for v in shares)


# ---------------------------------------------------------------------------------- terminal
def main_table(evals: Mapping[str, Mapping], ctx: ReportContext) -> Table:
    """The DQN family (Table 1) and the rule/random baselines as a rich table."""
    shown = {p: evals.get(p) for p in (*DQN_FAMILY, *BASELINES)}
    table = Table(title="DQN family (Table 1) and baselines",
                  caption=settings_line(shown, ctx), caption_justify="left")
    for col, justify in (("agent", "left"), ("success (ours)", "right"),
                         ("avg turns (user+system, ours)", "right"), ("success (paper)", "right"),
                         ("avg turn (paper)", "right")):
        table.add_column(col, justify=justify)
    for pair in DQN_FAMILY:
        success, turns = paper.TABLE1[pair]
        table.add_row(display_name(pair), mean_std(shown[pair], "success", 3),
                      mean_std(shown[pair], "turns", 2), f"{success:.3f}", f"{turns:.3f}")
    table.add_section()
    for pair in BASELINES:
        table.add_row(display_name(pair), mean_std(shown[pair], "success", 3),
                      mean_std(shown[pair], "turns", 2), "—", "—")
    return table
