"""The seed fan-out: local process pool and submitit (its local executor stands in for SLURM)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dpwa_cli.errors import DpwaError
from dpwa_cli.pipeline.executor import run_jobs


def square(x: int) -> int:
    if x < 0:
        raise DpwaError(f"job {x}: negative")
    return x * x


@pytest.mark.slow
def test_local_pool_keeps_job_order() -> None:
    assert run_jobs(square, [3, 1, 2, 0], workers=2, progress=False) == [9, 1, 4, 0]
    assert run_jobs(square, [5], workers=1) == [25]


@pytest.mark.slow
def test_job_errors_and_bad_options() -> None:
    with pytest.raises(DpwaError, match="job -1: negative"):
        run_jobs(square, [1, -1], workers=2, progress=False)
    with pytest.raises(DpwaError, match="executor"):
        run_jobs(square, [1], executor="ray")
    with pytest.raises(DpwaError, match="workers"):
        run_jobs(square, [1], workers=0)


@pytest.mark.slow
def test_submitit_local_executor(tmp_path: Path) -> None:
    results = run_jobs(square, [2, 3], executor="submitit", cluster="local",
                       log_dir=tmp_path / "logs", slurm={"timeout_min": 5})
    assert results == [4, 9]
    with pytest.raises(DpwaError, match="submitit job .* failed"):
        run_jobs(square, [-2], executor="submitit", cluster="local", log_dir=tmp_path / "logs2")
