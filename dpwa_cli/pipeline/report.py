"""The report stage's logic: tables, figures, aggregated curves and top-level metrics."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import pandas as pd
from rich.table import Table

from dpwa_cli import metrics, params
from dpwa_cli.atomic import atomic_path
from dpwa_cli.digests import file_sha256
from dpwa_cli.errors import DpwaError, shown
from dpwa_cli.failures import table as dialogue_table
from dpwa_cli.failures.causes import CAUSES
from dpwa_cli.layout import (
    BASELINES,
    BEST_FILE,
    DATA_METRICS_FILE,
    DIALOGUES_DIR,
    EVAL_DIR,
    FIGURES_DIR,
    HEADLINE_DIR,
    HEADLINE_FILE,
    JUDGES_FILE,
    NAMED,
    PRETRAIN_METRICS_FILE,
    REPORT_CURVES_DIR,
    REPORT_METRICS_FILE,
    RESULTS_FILE,
    REWARD_METRICS_DIR,
    RUN_DIR,
    SEEDS_DIR,
    TRANSFER_METRICS_FILE,
    WARM_START,
    json_file,
    named,
    rel,
    seed_dir_name,
    table_file,
    tsv_file,
)
from dpwa_cli.pipeline.machine import one_line
from dpwa_cli.report import (
    aggregate,
    claims,
    failures,
    figures,
    flags,
    intervals,
    monitor,
    provenance,
    results,
    tables,
    worlds,
)


def git_revision(cwd: Path) -> str:
    """``git rev-parse --short HEAD``, or "unknown" outside a git repository."""
    return provenance.git_state(cwd)["revision"]


def context(p: dict, git_rev: str) -> tables.ReportContext:
    return tables.ReportContext(git_rev=git_rev,
                                profile=params.get(p, "base.profile", default="paper", kind=str),
                                split_map=params.get(p, "data.split_map", kind=str))


def run(p: dict, metrics_dir: Path, policy_dir: Path, out: Path, git_rev: str,
        judges_path: Path | None = None, run_files: tuple[Path, Path | None] | None = None,
        state: dict | None = None, machine: dict | None = None,
        warm_start: Path | None = None) -> dict:
    """Read every input first, then write results.md, figures/, curves/, metrics.json (every
    summary number), the headline metrics directory (one small file per pair and reward),
    seeds/ (every per-seed value the Claims test) and, given ``run_files`` (the run's
    params.yaml and dvc.lock), run/ (provenance.py).

    ``out`` is written whole or not at all: everything is built in a scratch copy of it (what
    the report does not write, such as the judges' file, copied over) that replaces ``out`` in
    one step, so a report killed half-way leaves the previous one as it was.

    ``judges_path`` (default: the judges' file in ``out``, optional): the external judges'
    results, of which only the entries scoring this run's models count (their model hash: a
    seed's best checkpoint under ``policy_dir``, ``warm_start`` for the warm start's);
    ``state``: provenance.git_state of the checkout (default: ``git_rev``, dirty unknown);
    ``machine``: pipeline.machine.describe() of the machine the run was made on (recorded in
    results.md and run/provenance.json; None: not recorded)."""
    ctx = replace(context(p, git_rev), machine=one_line(machine) if machine else "")
    monitor_model = params.get(p, "train.monitor_reward", default="gan-vae-full",
                               kind=(str, type(None))) or "none"  # null: no monitor, no Fig. 2
    evals = _evals(metrics_dir)
    reward = aggregate.load_reward_metrics(metrics_dir / REWARD_METRICS_DIR)
    data = aggregate.load_json_object(metrics_dir / DATA_METRICS_FILE)
    pretrain = aggregate.load_json_object(metrics_dir / PRETRAIN_METRICS_FILE)
    transfer = aggregate.load_json_object(metrics_dir / TRANSFER_METRICS_FILE)
    seed_curves = evaluated_curves(p, evals, metrics_dir / EVAL_DIR, policy_dir)
    curves = {pair: aggregate.aggregate_curves(c, f"{Path(policy_dir) / pair}")
              for pair, c in seed_curves.items()}
    judged = worlds.load_judges(judges_path if judges_path is not None else out / JUDGES_FILE)
    judges = worlds.current_judges(judged, judged_hashes(judged, policy_dir, warm_start))
    correlations = monitor.monitor_correlations(seed_curves)
    ctx = replace(ctx, flags=flags.flags_of(curves), reach=intervals.reach_of(curves))
    per_seed = claims.seed_values(evals, judges, seed_curves)
    dialogues = dialogue_tables(metrics_dir, evals)
    with atomic_path(out) as tmp:
        _carry_over(Path(out), tmp)
        figs = figures.write_figures(tmp / FIGURES_DIR, curves, evals, reward, monitor_model)
        failure_figure = failures.write_figure(tmp / FIGURES_DIR, dialogues, CAUSES)
        (tmp / REPORT_CURVES_DIR).mkdir()
        for pair, curve in curves.items():
            aggregate.write_curve_tsv(tmp / REPORT_CURVES_DIR / tsv_file(pair), curve)
        (tmp / RESULTS_FILE).write_text(
            results.results_markdown(evals, reward, data, figs, list(curves), ctx, judges,
                                     correlations, monitor_model, pretrain, transfer, per_seed,
                                     failures.section(dialogues, evals, CAUSES, failure_figure)))
        summary = results.summary_metrics(evals, reward, data)
        if dialogues:
            summary["failures"] = failures.summary(dialogues, CAUSES)
        metrics.write(tmp / REPORT_METRICS_FILE, summary)
        (tmp / HEADLINE_DIR).mkdir()
        files = results.headline_files(evals, reward)
        for name, row in files.items():
            metrics.write(tmp / HEADLINE_DIR / json_file(name), row)
        metrics.write(tmp / HEADLINE_FILE, results.headline(files))
        (tmp / SEEDS_DIR).mkdir()
        summaries = claims.summaries_of(evals)
        for pair, measures in per_seed.items():
            summary_of = summaries.get(pair)
            metrics.write(tmp / SEEDS_DIR / json_file(pair), {
                **measures, **({"summary": {"mean": summary_of[0], "std": summary_of[1]}}
                               if summary_of else {})})
        if run_files is not None:
            provenance.write_run(tmp / RUN_DIR, *run_files,
                                 state if state is not None else {"revision": git_rev,
                                                                  "dirty": None},
                                 machine=machine)
    return summary


#: what the report writes inside reports/ (everything else there is carried over untouched)
REPORT_OUTPUTS = (RESULTS_FILE, FIGURES_DIR, REPORT_CURVES_DIR, REPORT_METRICS_FILE,
                  HEADLINE_DIR, HEADLINE_FILE, SEEDS_DIR, RUN_DIR)


def _carry_over(out: Path, tmp: Path) -> None:
    """``tmp`` made as the report's scratch copy of ``out``: every entry of ``out`` the report
    does not write (the judges' file, a reader's notes) copied in, with its bytes and times."""
    tmp.mkdir()
    if not out.is_dir():
        return
    for entry in sorted(out.iterdir()):
        if entry.name in REPORT_OUTPUTS:  # a previous run's record goes with its report
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.copytree(entry, tmp / entry.name, symlinks=True)
        else:
            shutil.copy2(entry, tmp / entry.name, follow_symlinks=False)


def judged_hashes(judges: dict, policy_dir: Path, warm_start: Path | None
                  ) -> dict[str, str | None]:
    """agent -> the content hash of the model it names, as this report reads it: a training
    output's best checkpoint under ``policy_dir``, the warm start's file (None: unknown, or no
    such file; the rule policy needs none)."""
    out: dict[str, str | None] = {}
    for agent in judges:
        pair, seed = worlds.judge_pair(agent)
        if seed is not None:
            path = Path(policy_dir) / pair / seed_dir_name(seed) / BEST_FILE
        else:
            path = warm_start if agent == WARM_START else None
        out[agent] = file_sha256(path) if path is not None else None
    return out


def dialogue_tables(metrics_dir: Path, evals: dict) -> dict[str, pd.DataFrame]:
    """The per-dialogue table of every evaluated pair that has one, checked against its eval file
    (DpwaError naming a corrupt or stale table)."""
    out, sources = {}, {}
    for name in evals:
        path = Path(metrics_dir) / DIALOGUES_DIR / table_file(name)
        if path.exists():
            out[name] = dialogue_table.read(path).to_pandas()
            sources[name] = rel(path, Path(metrics_dir).parent)
    failures.check_against_evals(out, evals, sources)
    return out


def evaluated_curves(p: dict, evals: dict, eval_dir: Path, policy_dir: Path
                     ) -> dict[str, dict[int, pd.DataFrame]]:
    """pair -> {seed: curve} for exactly the seeds each evaluated pair's eval file names (stale
    seed folders are never read), each curve as long as its trained budget makes it and ending
    at that budget (a curve of another run's budget is refused, naming it)."""
    out = {}
    for name, entry in evals.items():
        if name in BASELINES:
            continue
        eval_every = params.get(p, "train.eval_every", kind=int)
        path = eval_dir / json_file(name)
        seeds, frames = entry.get("seeds"), entry.get("frames")
        if not (isinstance(seeds, list) and seeds and all(
                isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
            raise DpwaError(f"{path}: 'seeds' must be the list of evaluated seeds, got "
                            f"{shown(seeds)} (re-run the evaluate stage)")
        if not isinstance(frames, int) or isinstance(frames, bool) or frames < 0:
            raise DpwaError(f"{path}: 'frames' must be the trained budget, got {shown(frames)}")
        out[name] = aggregate.named_seed_curves(policy_dir, name, seeds,
                                                frames // eval_every + 1, budget=frames,
                                                budget_from=named(NAMED.eval_metrics(name)))
    return out


def _evals(metrics_dir: Path) -> dict:
    """Every eval file under ``metrics_dir``/eval; DpwaError naming a missing folder."""
    metrics_dir = Path(metrics_dir)
    if not metrics_dir.is_dir():
        raise DpwaError(f"{metrics_dir}: metrics directory not found (run the pipeline first: "
                        "dvc repro)")
    if not (metrics_dir / EVAL_DIR).is_dir():
        raise DpwaError(f"{metrics_dir / EVAL_DIR}: no evaluation results (run the evaluate "
                        "stages first: dvc repro)")
    return aggregate.load_evals(metrics_dir / EVAL_DIR)


def main_table(metrics_dir: Path, params_path: Path, git_rev: str | None = None) -> Table:
    """The DQN-family (Table 1) + baselines table for ``dpwa report`` (rich)."""
    ctx = context(params.load(params_path),
                  git_rev if git_rev is not None else git_revision(Path(params_path).parent))
    return tables.main_table(_evals(metrics_dir), ctx)
