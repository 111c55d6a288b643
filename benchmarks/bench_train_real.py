"""End-to-end DQN training speed on the real simulator: env (agenda user, DST, encoder, decoder,
evaluator) + learner at the reference cadence + learning-curve evaluations, on one core.

Needs the pipeline's artifacts (data/raw, data/vocab, data/goals: `dvc repro goals vocab`).
Usage: OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_train_real.py [--frames N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from rich.console import Console
from rich.table import Table

from dpwa_cli import params
from dpwa_cli.pipeline.runs import train_seed
from dpwa_cli.pipeline.train import jobs_for


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=50_000)
    ap.add_argument("--pair", default="dqn-human")
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    args = ap.parse_args()
    p = params.load(args.params)
    p["train"]["monitor_reward"] = None
    table = Table("pair", "frames", "seconds", "frames/s", "500k frames (min)",
                  title="DQN training on the real env, one core (incl. evaluations every "
                        f"{p['train']['eval_every']} frames x {p['train']['eval_episodes']} dialogues)")
    with tempfile.TemporaryDirectory() as tmp:
        job = jobs_for(p, args.pair, [0], out_root=Path(tmp), resume=False)[0]
        job = replace(job, config=replace(job.config, max_frames=args.frames))
        start = time.perf_counter()
        summary = train_seed(job)
        secs = time.perf_counter() - start
    rate = args.frames / secs
    table.add_row(args.pair, f"{args.frames:,}", f"{secs:.1f}", f"{rate:,.0f}",
                  f"{500_000 / rate / 60:.1f}")
    Console().print(table)
    print(f"best success {summary['best'].get('success')} at {summary['best'].get('frames')} frames")


if __name__ == "__main__":
    main()
