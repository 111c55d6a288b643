"""WDQN-keep's Q-values on the real simulator: one seed of each named pair, trained one after the
other, and its learning curve every 10k frames: evaluation success, the training TD loss and the
mean max_a Q on the agent's own and on the expert memory's states (agents/dqn.py
q_diagnostics) against the largest return a dialogue can earn (docs/reference.md).

Needs the pipeline's artifacts (data/raw, data/vocab, data/goals; a learned-reward pair also its
reward model) in the project at --root. Not a timing: the machine's load does not matter.
Usage: OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python benchmarks/q_divergence.py --root . \\
[--frames 150000] [--seed 0] [--pairs wdqn-keep-rule-human,wdqn-keep-human] [--keep DIR]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core: numpy's BLAS too (before import)

import argparse  # noqa: E402
import tempfile  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import torch  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.progress import Progress  # noqa: E402
from rich.table import Table  # noqa: E402

from dpwa_cli import params  # noqa: E402
from dpwa_cli.layout import CURVE_FILE, Layout, seed_dir_name  # noqa: E402
from dpwa_cli.pipeline.runs import train_seed  # noqa: E402
from dpwa_cli.pipeline.train import jobs_for  # noqa: E402
from dpwa_cli.report.aggregate import read_curve  # noqa: E402
from dpwa_cli.report.flags import RETURN_BOUND  # noqa: E402

COLUMNS = (("success", "success", 3), ("loss", "TD loss (training)", 1),
           ("q_own", "mean max Q, own", 1), ("q_expert", "mean max Q, expert", 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("."), help="the project (params.yaml, data/)")
    ap.add_argument("--frames", type=int, default=150_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pairs", default="wdqn-keep-rule-human,wdqn-keep-human")
    ap.add_argument("--every", type=int, default=10_000, help="frames between printed rows")
    ap.add_argument("--keep", type=Path, default=None, help="keep each run's folder here")
    args = ap.parse_args()
    torch.set_num_threads(1)
    p = params.load(args.root / "params.yaml")
    p["train"]["monitor_reward"] = None  # no monitor model needed
    pairs = [s.strip() for s in args.pairs.split(",") if s.strip()]
    console = Console(width=140)
    with tempfile.TemporaryDirectory() as tmp:
        base = args.keep or Path(tmp)
        for pair in pairs:
            job = jobs_for(p, pair, [args.seed], Layout(args.root), pair_dir=base / pair,
                           resume=True)[0]
            job = replace(job, config=replace(job.config, max_frames=args.frames))
            with Progress(console=console, transient=True) as bar:
                bar.add_task(f"train {pair} seed {args.seed} ({args.frames:,} frames)", total=None)
                train_seed(job)
            curve = read_curve(base / pair / seed_dir_name(args.seed) / CURVE_FILE)
            table = Table("frames", *(label for _, label, _ in COLUMNS),
                          title=f"{pair}, seed {args.seed} (largest return of a dialogue: "
                                f"{RETURN_BOUND:g})")
            for _, row in curve[curve["frames"] % args.every == 0].iterrows():
                table.add_row(f"{int(row['frames']):,}", *(
                    "" if col not in row or row[col] != row[col] else f"{row[col]:.{d}f}"
                    for col, _, d in COLUMNS))
            console.print(table)


if __name__ == "__main__":
    main()
