"""Help texts that read as written: each docstring paragraph reflowed to one line before Typer
renders it, so rich wraps whole sentences at the terminal's width.

Typer joins the lines of a command's first paragraph but keeps the hard line breaks of the
others, and rich then wraps each source line on its own: at 80 columns a sentence breaks twice,
once where the docstring did and once where the terminal does. Joining each paragraph's lines
(a blank line still separates paragraphs; a line starting with ``- ``, ``* `` or ``1. `` starts a
list item) leaves one wrap, rich's. Typer's markdown mode would join them too, but it reads
``<pair>`` as HTML and drops it.
"""

from __future__ import annotations

import inspect
import re

import typer

_ITEM = re.compile(r"(?:[-*]|\d+[.)])\s")


def reflow(text: str | None) -> str | None:
    """``text`` with the lines of each paragraph joined by single spaces (list items kept on
    lines of their own; a paragraph starting with ``\\b``, click's no-rewrap mark, kept as is)."""
    if text is None:
        return None
    paragraphs = []
    for paragraph in inspect.cleandoc(text).split("\n\n"):
        if paragraph.startswith("\b"):
            paragraphs.append(paragraph)
            continue
        lines: list[str] = []
        for line in paragraph.splitlines():
            line = line.strip()
            if lines and not _ITEM.match(line):
                lines[-1] = f"{lines[-1]} {line}"
            else:
                lines.append(line)
        paragraphs.append("\n".join(lines))
    return "\n\n".join(paragraphs)


def reflow_app(app: typer.Typer) -> None:
    """Reflow the help of ``app``, its commands and its sub-apps (their docstrings, when no
    ``help=`` was given), in place; call it once every command is registered."""
    app.info.help = reflow(app.info.help if isinstance(app.info.help, str) else None)
    for command in app.registered_commands:
        command.help = reflow(command.help or inspect.getdoc(command.callback))
    for group in app.registered_groups:
        if group.typer_instance is not None:
            reflow_app(group.typer_instance)
