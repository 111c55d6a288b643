"""The paper's figures from the aggregated learning curves (matplotlib, Agg, no pyplot state).

Each figure plots, per pair, the mean over seeds with a ±std band against training frames. A
figure none of whose curves exists is skipped (and the report says so). Output is deterministic:
fixed size and dpi, matplotlib's default style (no local matplotlibrc), no timestamp or software
tag in the PNG.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import matplotlib.style
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dpwa_cli.atomic import atomic_path
from dpwa_cli.layout import FIGURE_FILES, NAMED, named
from dpwa_cli.report import paper
from dpwa_cli.report.aggregate import value
from dpwa_cli.report.flags import RETURN_BOUND
from dpwa_cli.report.tables import (
    DQN_FAMILY,
    PPO_FAMILY,
    RULE_EXPERT_PAIRS,
    TRANSFER_PREFIX,
    display_name,
    transfer_pairs,
)

FIGSIZE = (9.0, 4.6)
DPI = 120
_RC = {"svg.hashsalt": "dpwa", "font.size": 9, "axes.grid": True, "grid.alpha": 0.3}
_BAND = "line: mean over seeds, band: ± std"
PPO_CURVES = tuple(p for p in PPO_FAMILY if p != "supervised-warmup")
#: the pairs whose Q-values the Q figure draws: Table 1's and the rule-expert readings'
Q_PAIRS = (*DQN_FAMILY, *RULE_EXPERT_PAIRS)
MONITORED = ("dqn-human", "dqn-gan-vae")
#: the training outputs, as a skipped figure's note names them
_POLICIES = named(NAMED.policy_dir)


@dataclass(frozen=True)
class FigureResult:
    """One figure of the report: its file name, caption, and whether it was written (and why not)."""

    file: str
    caption: str
    written: bool
    note: str = ""


def _has(curve: pd.DataFrame | None, column: str) -> bool:
    col = f"{column}_mean"
    return curve is not None and col in curve.columns and curve[col].notna().any()


def _band(ax, curve: pd.DataFrame, column: str, label: str, color) -> None:
    x = curve["frames"].to_numpy(dtype=float)
    mean = curve[f"{column}_mean"].to_numpy(dtype=float)
    std = np.nan_to_num(curve[f"{column}_std"].to_numpy(dtype=float))
    seeds = int(curve["seeds"].iloc[0]) if "seeds" in curve.columns and len(curve) else 0
    ax.plot(x, mean, color=color, linewidth=1.6, label=f"{label} ({seeds} seed{'s' * (seeds != 1)})")
    ax.fill_between(x, mean - std, mean + std, color=color, alpha=0.18, linewidth=0)


def _new_figure(title: str, ylabel: str) -> tuple[Figure, object]:
    fig = Figure(figsize=FIGSIZE, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_title(title)
    ax.set_xlabel("training frames (system turns)")
    ax.set_ylabel(ylabel)
    return fig, ax


def _save(fig: Figure, path: Path) -> None:
    fig.legend(loc="outside right upper", fontsize=8, frameon=False)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI, metadata={"Software": None})


def _colors(n: int):
    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def _success_figure(path: Path, curves: Mapping[str, pd.DataFrame | None], pairs: Sequence[str],
                    title: str, hlines: Sequence[tuple[float, str]] = ()) -> bool:
    present = [p for p in pairs if _has(curves.get(p), "success")]
    if not present:
        return False
    fig, ax = _new_figure(title, "success rate (strict, evaluation dialogues)")
    colors = _colors(len(pairs))
    for i, pair in enumerate(pairs):
        if pair in present:
            _band(ax, curves[pair], "success", display_name(pair), colors[i])
    for y, label in hlines:
        ax.axhline(y, color="0.35", linestyle="--", linewidth=1.1, label=label)
    ax.set_ylim(-0.02, 1.02)
    _save(fig, path)
    return True


def _reward_figure(path: Path, curves: Mapping[str, pd.DataFrame | None],
                   human_val: float | None, model: str) -> bool:
    present = [p for p in MONITORED if _has(curves.get(p), "reward_monitor")]
    if not present:
        return False
    fig, ax = _new_figure(f"Fig. 2: r_GAN-VAE reward of the evaluation dialogues during "
                          f"training\n{_BAND}", f"mean D(s, a) of the reward model {model}")
    colors = _colors(len(MONITORED))
    for i, pair in enumerate(MONITORED):
        if pair in present:
            _band(ax, curves[pair], "reward_monitor", display_name(pair), colors[i])
    if human_val is not None:
        ax.axhline(human_val, color="black", linestyle="--", linewidth=1.1,
                   label=f"human validation dialogues (ours: {human_val:.3f})")
    ax.axhline(paper.HUMAN_VAL_D, color="0.55", linestyle=":", linewidth=1.1,
               label=f"human validation, paper (≈ {paper.HUMAN_VAL_D:.2f})")
    ax.set_ylim(-0.02, 1.02)
    _save(fig, path)
    return True


def _q_figure(path: Path, curves: Mapping[str, pd.DataFrame | None]) -> bool:
    """Mean over seeds of max_a Q on the agent's own states (solid) and on the expert memory's
    (dashed) for the DQN family, against the largest return a dialogue can earn."""
    present = [p for p in Q_PAIRS if _has(curves.get(p), "q_own") or _has(curves.get(p), "q_expert")]
    if not present:
        return False
    fig, ax = _new_figure("Q-values of the DQN family: mean over seeds of max_a Q(s, a)\n"
                          "solid: the agent's own replay states, dashed: the expert memory's",
                          "mean max_a Q (symmetric log scale)")
    cmap = matplotlib.colormaps["tab20"]
    for i, pair in enumerate(Q_PAIRS):
        if pair not in present:
            continue
        color, x = cmap(i % 20), curves[pair]["frames"].to_numpy(dtype=float)
        for column, style, label in (("q_own", "-", display_name(pair)), ("q_expert", "--", None)):
            if _has(curves[pair], column):
                ax.plot(x, curves[pair][f"{column}_mean"].to_numpy(dtype=float), style,
                        color=color, linewidth=1.4, label=label)
    ax.axhline(RETURN_BOUND, color="black", linestyle=":", linewidth=1.3,
               label=f"largest return of a dialogue ({RETURN_BOUND:g})")
    ax.set_yscale("symlog", linthresh=10.0)
    _save(fig, path)
    return True


def write_figures(out_dir: str | Path, curves: Mapping[str, pd.DataFrame | None],
                  evals: Mapping[str, Mapping], reward: Mapping[str, Mapping],
                  monitor_model: str = "gan-vae-full") -> list[FigureResult]:
    """Write Figs. 1-4 and the DQN family's Q figure into ``out_dir`` (those with at least
    one curve); describe each.

    ``monitor_model`` is the reward model whose mean D the curves' ``reward_monitor`` column
    holds (params ``train.monitor_reward``); Fig. 2's reference line is its mean D on human
    validation pairs (``d_real_val`` of ``metrics/reward/<monitor_model>.json``).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    human_val = (reward.get(monitor_model) or {}).get("d_real_val")
    human_val = float(human_val) if isinstance(human_val, int | float) else None
    warmup = value(evals.get("supervised-warmup"), "success")
    ppo_lines = [(warmup, "supervised warm-up (evaluated)")] if warmup is not None else []
    transfer = transfer_pairs(curves)
    results = []
    with matplotlib.style.context("default"), matplotlib.rc_context(_RC):
        specs = [
            (FIGURE_FILES["fig1"], "Fig. 1: learning curves of the DQN family",
             lambda p: _success_figure(p, curves, DQN_FAMILY, "Fig. 1: DQN family, success rate "
                                       f"during training\n{_BAND}"),
             f"{_POLICIES}/{{" + ",".join(DQN_FAMILY) + "}"),
            (FIGURE_FILES["fig2"],
             "Fig. 2: r_GAN-VAE reward during training vs human validation dialogues",
             lambda p: _reward_figure(p, curves, human_val, monitor_model),
             f"a `reward_monitor` column in {_POLICIES}/{{" + ",".join(MONITORED) + "}"),
            (FIGURE_FILES["fig3"], "Fig. 3: learning curves of the PPO family",
             lambda p: _success_figure(p, curves, PPO_CURVES, "Fig. 3: PPO family, success rate "
                                       f"during training\n{_BAND}", ppo_lines),
             f"{_POLICIES}/{{" + ",".join(PPO_CURVES) + "}"),
            (FIGURE_FILES["fig4"], "Fig. 4: transfer to the Hotel domain",
             lambda p: _success_figure(p, curves, transfer, "Fig. 4: Hotel-domain transfer, "
                                       f"success rate during training\n{_BAND}"),
             f"{_POLICIES}/{TRANSFER_PREFIX}*"),
            (FIGURE_FILES["q"], "Q-values of the DQN family against the largest return",
             lambda p: _q_figure(p, curves),
             f"a `q_own` column in {_POLICIES}/{{" + ",".join(Q_PAIRS) + "}"),
        ]
        for file, caption, draw, needs in specs:
            written = draw(out_dir / file)
            note = "" if written else f"skipped: no learning curve yet ({needs})"
            results.append(FigureResult(file, caption, written, note))
    return results
