"""The report stage's logic: tables, figures, aggregated curves and top-level metrics."""

from __future__ import annotations

import subprocess
from pathlib import Path

from rich.table import Table

from dpwa_cli import metrics, params
from dpwa_cli.atomic import atomic_path, write_text
from dpwa_cli.report import aggregate, figures, monitor, results, tables, worlds


def git_revision(cwd: Path) -> str:
    """``git rev-parse --short HEAD``, or "unknown" outside a git repository."""
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=cwd, capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"


def context(p: dict, git_rev: str) -> tables.ReportContext:
    return tables.ReportContext(git_rev=git_rev,
                                profile=params.get(p, "base.profile", default="paper", kind=str),
                                split_map=params.get(p, "data.split_map", kind=str))


def run(p: dict, metrics_dir: Path, policy_dir: Path, out: Path, git_rev: str,
        judges_path: Path | None = None) -> dict:
    """Read every input first, then write results.md, figures/, curves/, metrics.json (every
    summary number) and the headline metrics directory (one small file per pair and reward).

    ``judges_path`` (default ``<out>/judges.json``, optional): the external judges' results."""
    ctx = context(p, git_rev)
    monitor_model = params.get(p, "train.monitor_reward", default="gan-vae-full",
                               kind=(str, type(None))) or "none"  # null: no monitor, no Fig. 2
    evals = aggregate.load_evals(metrics_dir / "eval")
    reward = aggregate.load_reward_metrics(metrics_dir / "reward")
    data = aggregate.load_json_object(metrics_dir / "data.json")
    pretrain = aggregate.load_json_object(metrics_dir / "pretrain.json")
    transfer = aggregate.load_json_object(metrics_dir / "transfer.json")
    seed_curves = {pair: aggregate.seed_curves(policy_dir, pair)
                   for pair in aggregate.curve_pairs(policy_dir)}
    curves = {pair: aggregate.aggregate_curves(c, f"{Path(policy_dir) / pair}")
              for pair, c in seed_curves.items()}
    judges = worlds.load_judges(judges_path if judges_path is not None else out / "judges.json")
    correlations = monitor.monitor_correlations(seed_curves)
    with atomic_path(out / "figures") as tmp:
        figs = figures.write_figures(tmp, curves, evals, reward, monitor_model)
    with atomic_path(out / "curves") as tmp:
        tmp.mkdir()
        for pair, curve in curves.items():
            aggregate.write_curve_tsv(tmp / f"{pair}.tsv", curve)
    write_text(out / "results.md",
               results.results_markdown(evals, reward, data, figs, list(curves), ctx, judges,
                                        correlations, monitor_model, pretrain, transfer))
    summary = results.summary_metrics(evals, reward, data)
    metrics.write(out / "metrics.json", summary)
    with atomic_path(out / "metrics") as tmp:
        tmp.mkdir()
        for name, row in results.headline_files(evals, reward).items():
            metrics.write(tmp / f"{name}.json", row)
    return summary


def main_table(metrics_dir: Path, params_path: Path, git_rev: str | None = None) -> Table:
    """The DQN-family (Table 1) + baselines table for ``dpwa report`` (rich)."""
    ctx = context(params.load(params_path),
                  git_rev if git_rev is not None else git_revision(Path(params_path).parent))
    return tables.main_table(aggregate.load_evals(Path(metrics_dir) / "eval"), ctx)
