"""Every ``dpwa ... --help`` at 80 columns reads as its docstring was written: each paragraph's
words in order, wrapped once (by rich, at the terminal's width), never where the docstring's
source had a hard line break; no line wider than the terminal (dpwa_cli/help_text.py)."""

from __future__ import annotations

import pytest
import typer
from typer.testing import CliRunner

from dpwa_cli.cli import app
from dpwa_cli.help_text import reflow

WIDTH = 80
TEXT = WIDTH - 2  # rich pads the help text with a space each side
runner = CliRunner()


def _commands() -> list[tuple[list[str], object]]:
    """(argument path, click command) of the app, every group and every command."""
    out = []

    def walk(path: list[str], command) -> None:
        out.append((path, command))
        if hasattr(command, "commands"):  # a group (typer's own click)
            for name, sub in sorted(command.commands.items()):
                walk([*path, name], sub)

    walk([], typer.main.get_command(app))
    return out


COMMANDS = _commands()


def test_every_command_is_reached() -> None:
    names = {" ".join(p) for p, _ in COMMANDS}
    assert {"", "train", "evaluate", "inspect", "inspect state", "reward score"} <= names


def _description(output: str) -> list[str]:
    """The help's prose lines: after the usage line, before the first options panel."""
    lines = output.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip().startswith("Usage:")) + 1
    end = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("╭")), len(lines))
    return [ln.strip() for ln in lines[start:end]]


@pytest.mark.parametrize("path,command", COMMANDS, ids=[" ".join(p) or "dpwa" for p, _ in COMMANDS])
def test_help_reads_as_written(path: list[str], command) -> None:
    result = runner.invoke(app, [*path, "--help"], terminal_width=WIDTH, env={"COLUMNS": str(WIDTH)})
    assert result.exit_code == 0, result.output
    assert all(len(line) <= WIDTH for line in result.output.splitlines())
    printed = _description(result.output)
    # the printed paragraphs (blank lines between them)
    paragraphs: list[list[str]] = [[]]
    for line in printed:
        if line:
            paragraphs[-1].append(line)
        elif paragraphs[-1]:
            paragraphs.append([])
    paragraphs = [p for p in paragraphs if p]
    written = [p for p in (reflow(command.help) or "").split("\n\n") if p.strip()]
    assert [" ".join(" ".join(p).split()) for p in paragraphs] == \
        [" ".join(p.split()) for p in written]
    for para in paragraphs:  # each line break is rich's: the next word would not have fit
        for line, nxt in zip(para, para[1:], strict=False):
            assert len(line) + 1 + len(nxt.split()[0]) > TEXT, (line, nxt)


def test_reflow_joins_lines_and_keeps_paragraphs_and_items() -> None:
    text = """First line
    goes on.

    Second paragraph,
    one sentence.
    - an item
      continued
    - another

    \b
    kept
    as is"""
    assert reflow(text) == ("First line goes on.\n\nSecond paragraph, one sentence.\n"
                            "- an item continued\n- another\n\n\b\nkept\nas is")
    assert reflow(None) is None
