"""Fan independent jobs (one per seed) out over local processes or a SLURM cluster (submitit).

One DVC process owns ``dvc.lock``; the seeds of a stage run in parallel beneath it.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rich.progress import Progress

from dpwa_cli import threads
from dpwa_cli.errors import DpwaError
from dpwa_cli.params_schema import EXECUTORS


def run_jobs(fn: Callable[[Any], Any], jobs: Sequence[Any], *, executor: str = "local",
             workers: int = 1, log_dir: Path | None = None, cluster: str | None = None,
             slurm: dict | None = None, progress: bool = True, label: str = "jobs") -> list:
    """``[fn(job) for job in jobs]``, computed in parallel; results keep the order of ``jobs``.

    ``executor="local"``: a process pool of ``workers`` (spawned, single-threaded BLAS); one
    worker or one job runs in this process, where its threads were pinned in time
    (dpwa_cli/threads.py), else in one spawned worker, so the bits never depend on ``workers``;
    ``"submitit"``: a job array on ``cluster`` (None = auto-detect SLURM, "local" = local
    subprocesses, as the tests use), with ``slurm`` options passed to ``update_parameters``.
    A job's DpwaError reaches the caller as it is.
    """
    if executor not in EXECUTORS:
        raise DpwaError(f"executor: expected one of {', '.join(EXECUTORS)}, got {executor!r}")
    if workers < 1:
        raise DpwaError(f"workers: expected a positive number, got {workers}")
    if executor == "submitit":
        return _submitit(fn, jobs, log_dir or Path("logs/submitit"), cluster, slurm or {})
    threads.pin()  # inherited by the workers (already set when dpwa_cli was imported)
    if (workers == 1 or len(jobs) <= 1) and threads.PINNED_IN_TIME:
        results = []
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task(label, total=len(jobs))
            for job in jobs:
                results.append(fn(job))
                bar.advance(task)
        return results
    results: list = [None] * len(jobs)
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool, \
            Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(label, total=len(jobs))
        futures = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
        for future in cf.as_completed(futures):
            results[futures[future]] = future.result()
            bar.advance(task)
    return results


def _submitit(fn, jobs, log_dir: Path, cluster: str | None, slurm: dict) -> list:
    import submitit

    ex = submitit.AutoExecutor(folder=str(log_dir), cluster=cluster)
    if slurm:
        ex.update_parameters(**slurm)
    submitted = ex.map_array(fn, list(jobs))
    results = []
    for job in submitted:
        try:
            results.append(job.result())
        except submitit.core.utils.FailedJobError as exc:
            message = str(exc).strip().splitlines()
            hint = next((m for m in reversed(message) if "DpwaError" in m), message[-1] if message else "")
            raise DpwaError(f"submitit job {job.job_id} failed: {hint.strip()}") from None
    return results
