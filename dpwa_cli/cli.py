"""The `dpwa` command line: the same functions the DVC stages run, plus inspection tools."""

from __future__ import annotations

import functools
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from dpwa_cli import params as params_io
from dpwa_cli.errors import DpwaError

app = typer.Typer(help="Guided dialogue policy learning without adversarial learning in the loop.",
                  no_args_is_help=True, add_completion=False)
inspect_app = typer.Typer(help="Look inside pipeline artifacts.", no_args_is_help=True)
app.add_typer(inspect_app, name="inspect")
console = Console()
err_console = Console(stderr=True)

ParamsOpt = typer.Option(Path("params.yaml"), "--params", help="Parameter file.")


def one_line_errors(fn):
    """Turn DpwaError into `error: <message>` and exit status 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except DpwaError as exc:
            err_console.print(f"[red]error:[/red] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(1) from None

    return wrapper


@app.command()
@one_line_errors
def fetch(params: Path = ParamsOpt, dest: Path = typer.Option(Path("data/raw/multiwoz"))) -> None:
    """Fetch the MultiWOZ split files and DBs (mirror copy or pinned download, SHA-256 checked)."""
    from dpwa_cli.data.fetch import fetch as fetch_files
    from stages.fetch import config_from_params

    config = config_from_params(params)
    hashes = fetch_files(dest, config)
    console.print(f"fetched {len(hashes)} files into {dest} (source: {config.source})")


@app.command()
@one_line_errors
def preprocess(params: Path = ParamsOpt) -> None:
    """Replay every split through the DST into data/processed/{train,val,test}.parquet."""
    from stages import preprocess as stage

    result = stage.run(params_io.load(params), Path("data/raw/multiwoz"), Path("data/processed"),
                       Path("metrics/preprocess.json"))
    _print_split_metrics(result)


@app.command()
@one_line_errors
def vocab(params: Path = ParamsOpt) -> None:
    """Build the action vocabulary and the action-labelled tables in data/vocab/."""
    from stages import vocab as stage

    result = stage.run(params_io.load(params), Path("data/processed"), Path("data/raw/multiwoz"),
                       Path("data/vocab"), Path("metrics/preprocess.json"), Path("metrics/data.json"))
    _print_split_metrics(result)


def _print_split_metrics(result: dict) -> None:
    table = Table("split", *[k for k in result["train"]])
    for split in ("train", "val", "test"):
        table.add_row(split, *[_fmt(v) for v in result[split].values()])
    console.print(table)


def _fmt(value) -> str:
    return f"{value:.4f}" if isinstance(value, float) else str(value)


@inspect_app.command("state")
@one_line_errors
def inspect_state(
    dialogue_id: str,
    turn: int = typer.Argument(..., help="Index of the system turn in the dialogue log."),
    tables_dir: Path = typer.Option(Path("data/processed"), "--tables"),
) -> None:
    """Print the named active bits of one state of the preprocessed tables."""
    import pyarrow.compute as pc

    from dpwa_cli.data import tables
    from dpwa_cli.multiwoz.state import describe

    for split in ("train", "val", "test"):
        table = tables.read(tables_dir / f"{split}.parquet")
        mask = pc.and_(pc.equal(table.column("dialogue_id"), dialogue_id),
                       pc.equal(table.column("turn"), turn))
        rows = table.filter(mask)
        if rows.num_rows:
            break
    else:
        raise DpwaError(f"{tables_dir}: no row with dialogue_id {dialogue_id!r} and turn {turn}")
    bits = tables.states(rows)[0]
    out = Table("bit", "block", "name", title=f"{dialogue_id} turn {turn} ({split})")
    for index, block, name in describe(bits):
        out.add_row(str(index), block, name)
    console.print(out)
    console.print(f"user act: {rows.column('user_act')[0].as_py()}")
    console.print(f"system act: {rows.column('system_act')[0].as_py()}")


if __name__ == "__main__":
    app()
