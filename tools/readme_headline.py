"""Rewrite the README's headline results table from a report's per-pair summaries.

    python tools/readme_headline.py                 # README.md from reports/metrics/
    python tools/readme_headline.py --check         # exit 1 if README.md is out of date

The rows (agent label and pair) stay as the README lists them; each row's two success columns
are read from ``<metrics>/<pair>.json`` and its paper column from ``dpwa_cli/report/paper.py``,
so the table is what ``tests/test_readme_results.py`` checks it against.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from dpwa_cli.errors import DpwaError
from dpwa_cli.report.paper import PPO_TEXT, TABLE1

START, END = "<!-- headline:start -->", "<!-- headline:end -->"
HEADER = ("| agent | pair | success, paper's world (ours) | success, ConvLab-2 world (ours) "
          "| success (paper) |\n|---|---|---|---|---|\n")


def paper_cell(pair: str) -> str:
    """The paper's number for ``pair``: Table 1's success, the §5.2 text, or a dash."""
    if pair in TABLE1:
        return f"{TABLE1[pair][0]:.3f}"
    return PPO_TEXT.get(pair, "—")


def table_rows(block: str, source: Path) -> list[tuple[str, str]]:
    """The (agent label, pair) of each data row of the headline block."""
    rows = []
    for line in block.splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        m = re.fullmatch(r"`([a-z0-9-]+)`", cells[1]) if len(cells) == 5 else None
        if m is None:
            raise DpwaError(f"{source}: headline row {line.strip()!r} is not "
                            "| agent | `pair` | … | … | … |")
        rows.append((cells[0], m.group(1)))
    return rows


def render(text: str, metrics_dir: Path, source: Path) -> str:
    """``text`` with the table between the headline markers rebuilt from ``metrics_dir``."""
    if START not in text or END not in text:
        raise DpwaError(f"{source}: no {START} … {END} block")
    head, rest = text.split(START, 1)
    block, tail = rest.split(END, 1)
    lines = [line for line in block.strip().splitlines() if line.strip()]
    out = []
    for agent, pair in table_rows("\n".join(lines), source):
        path = metrics_dir / f"{pair}.json"
        try:
            m = json.loads(path.read_text())
            home, cl2 = float(m["success"]), float(m["success_convlab2"])
        except FileNotFoundError:
            raise DpwaError(f"{path}: missing (the report has no pair {pair!r})") from None
        except (ValueError, KeyError, TypeError) as exc:
            raise DpwaError(f"{path}: expected JSON with success and success_convlab2 "
                            f"({exc})") from None
        out.append(f"| {agent} | `{pair}` | {home:.3f} | {cl2:.3f} | {paper_cell(pair)} |\n")
    return f"{head}{START}\n{HEADER}{''.join(out)}{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--readme", type=Path, default=Path("README.md"))
    ap.add_argument("--metrics", type=Path, default=Path("reports/metrics"))
    ap.add_argument("--check", action="store_true", help="only report whether it is current")
    args = ap.parse_args(argv)
    try:
        text = args.readme.read_text()
        new = render(text, args.metrics, args.readme)
    except (DpwaError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if args.check:
        if new != text:
            print(f"{args.readme}: headline table differs from {args.metrics}", file=sys.stderr)
            return 1
        return 0
    if new != text:
        from dpwa_cli.atomic import write_text

        write_text(args.readme, new)
        print(f"{args.readme}: headline table rewritten from {args.metrics}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
