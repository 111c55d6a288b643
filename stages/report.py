"""Stage `report`: tables, figures, aggregated curves and top-level metrics under ``reports/``."""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

from rich.table import Table

from dpwa_cli import metrics, params
from dpwa_cli.atomic import atomic_path, write_text
from dpwa_cli.errors import exit_on_error
from dpwa_cli.report import aggregate, figures, results, tables


def git_revision(cwd: Path = Path(".")) -> str:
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


def run(p: dict, metrics_dir: Path, policy_dir: Path, out: Path, git_rev: str) -> dict:
    """Read every input first, then write results.md, figures/, curves/ and metrics.json."""
    ctx = context(p, git_rev)
    monitor = params.get(p, "train.monitor_reward", default="gan-vae-full", kind=str)
    evals = aggregate.load_evals(metrics_dir / "eval")
    reward = aggregate.load_reward_metrics(metrics_dir / "reward")
    data = aggregate.load_json_object(metrics_dir / "data.json")
    curves = aggregate.all_curves(policy_dir)
    with atomic_path(out / "figures") as tmp:
        figs = figures.write_figures(tmp, curves, evals, reward, monitor)
    with atomic_path(out / "curves") as tmp:
        tmp.mkdir()
        for pair, curve in curves.items():
            aggregate.write_curve_tsv(tmp / f"{pair}.tsv", curve)
    write_text(out / "results.md",
               results.results_markdown(evals, reward, data, figs, list(curves), ctx))
    summary = results.summary_metrics(evals, reward, data)
    metrics.write(out / "metrics.json", summary)
    return summary


def main_table(metrics_dir: Path = Path("metrics"), params_path: Path = Path("params.yaml"),
               git_rev: str | None = None) -> Table:
    """The DQN-family (Table 1) + baselines table for ``dpwa report`` (rich)."""
    ctx = context(params.load(params_path), git_rev if git_rev is not None else git_revision())
    return tables.main_table(aggregate.load_evals(Path(metrics_dir) / "eval"), ctx)


@exit_on_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument("--metrics-dir", type=Path, default=Path("metrics"))
    parser.add_argument("--policy-dir", type=Path, default=Path("models/policy"))
    parser.add_argument("--out", type=Path, default=Path("reports"))
    args = parser.parse_args()
    summary = run(params.load(args.params), args.metrics_dir, args.policy_dir, args.out,
                  git_revision())
    print(f"wrote {args.out}/results.md, figures/, curves/ and metrics.json "
          f"({sum(1 for k in summary if k not in ('reward', 'data'))} evaluated pairs)")


if __name__ == "__main__":
    main()
