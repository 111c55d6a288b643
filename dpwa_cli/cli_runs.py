"""The `dpwa` commands that look at runs without changing them: ``status`` (how far the
pipeline's training is, from the seeds' curves) and ``compare`` (DVC experiments side by side,
through DVC's Python API). Registered by cli.py; each imports its libraries when it runs, so
the CLI starts without them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from dpwa_cli import params as params_io
from dpwa_cli.layout import Layout

console = Console()


def status(params: Annotated[Path, typer.Option("--params", help="Parameter file.")] = Path(
        "params.yaml")) -> None:
    """Every pair of the pipeline: its seeds done, in flight (frames, latest success) and
    waiting, and an ETA for the whole run from the measured rates.

    Read from the seeds' curves and checkpoints under models/policy/ (what the trainers write;
    nothing is written), so it works from another terminal while `dvc repro` or `dvc exp run`
    trains. Run it in the project.
    """
    from dpwa_cli.agents.system_agent import find_root
    from dpwa_cli.pipeline.progress import status_table
    from dpwa_cli.pipeline.status import pipeline_status

    root = find_root(Path.cwd())
    p = params_io.load(params if params.is_absolute() or params.exists() else root / params)
    from dpwa_cli.pipeline.train import execution

    console.print(status_table(pipeline_status(p, Layout(root)), execution(p)["workers"]))


def compare(
    experiments: Annotated[list[str] | None, typer.Argument(
        help="Experiment names or revs (default: every experiment of HEAD).")] = None,
    params: Annotated[Path, typer.Option("--params", help="Parameter file.")] = Path(
        "params.yaml"),
) -> None:
    """DVC experiments side by side: pairs as rows, each experiment's success in each world as
    columns, and the parameters that differ between them on top.

    Read through DVC's Python API (dvc.api.exp_show) from the report's headline file,
    reports/headline.json; `dvc exp show` lists the experiments.
    """
    from dpwa_cli.agents.system_agent import find_root
    from dpwa_cli.pipeline import compare as lib

    root = find_root(Path.cwd())
    p = params_io.load(params if params.is_absolute() or params.exists() else root / params)
    rows = lib.select(lib.experiment_rows(root), experiments or [])
    table = lib.compare_table(rows, lib.param_keys_of(rows, p))
    from rich.measure import Measurement

    width = Measurement.get(console, console.options.update_width(10_000), table).maximum
    (console if width <= console.width else Console(width=width)).print(table)
