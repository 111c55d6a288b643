"""The README's headline results table quotes the committed report: each row's success rates
are those of the committed ``reports/metrics/<pair>.json`` (the report stage's per-pair summaries;
a set-up run rewrites the workspace's copies, which this test never reads), and its
paper column is the paper's number as ``dpwa_cli/report/paper.py`` holds it. A re-run that
changes the report without the README (or the other way round) fails here."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from dpwa_cli.report.paper import PPO_TEXT, TABLE1
from tests.helpers import committed

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
START, END = "<!-- headline:start -->", "<!-- headline:end -->"


def headline_rows(text: str) -> list[list[str]]:
    """The cells of the table between the headline markers (header and rule rows dropped)."""
    if START not in text or END not in text:
        raise AssertionError(f"README.md: no {START} … {END} block")
    block = text[text.index(START) + len(START):text.index(END)]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in block.splitlines() if line.strip().startswith("|")]
    return [r for r in rows[2:] if r]


ROWS = headline_rows(README.read_text())


def _pair(cell: str) -> str:
    m = re.fullmatch(r"`([a-z0-9-]+)`", cell)
    assert m, f"pair cell {cell!r} is not a backticked pair name"
    return m.group(1)


def test_headline_table_has_the_main_pairs():
    pairs = {_pair(r[1]) for r in ROWS}
    assert {"dqn-human", "dqn-gan-vae", "wdqn-gan-ae", "ppo-human", "gail-adv"} <= pairs


@pytest.mark.parametrize("row", ROWS, ids=[r[1].strip("`") for r in ROWS])
def test_headline_row_quotes_the_committed_report(row):
    agent, pair_cell, home, convlab2, paper = row
    pair = _pair(pair_cell)
    metrics = json.loads(committed(f"reports/metrics/{pair}.json"))  # never the workspace's
    assert home == f"{metrics['success']:.3f}", f"{pair}: README {home}, report {metrics['success']}"
    assert convlab2 == f"{metrics['success_convlab2']:.3f}", pair
    if pair in TABLE1:
        assert paper == f"{TABLE1[pair][0]:.3f}", pair
    elif pair in PPO_TEXT:
        assert paper == PPO_TEXT[pair], pair
    else:
        assert paper == "—", pair


def _headline_tool(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPO / "tools" / "readme_headline.py"), *args],
                          cwd=REPO, capture_output=True, text=True, timeout=120, check=False)


def test_headline_tool_rebuilds_the_table_from_a_report(tmp_path: Path) -> None:
    """tools/readme_headline.py: the committed README is current against the committed report,
    a changed summary rewrites its row (and only the table), and a missing one is named."""
    readme, metrics = tmp_path / "README.md", tmp_path / "metrics"
    metrics.mkdir()
    readme.write_text(committed("README.md"))
    pairs = [_pair(r[1]) for r in headline_rows(readme.read_text())]
    for pair in pairs:
        (metrics / f"{pair}.json").write_text(committed(f"reports/metrics/{pair}.json"))
    common = ["--readme", str(readme), "--metrics", str(metrics)]
    assert _headline_tool(*common, "--check").returncode == 0

    summary = json.loads((metrics / "dqn-human.json").read_text())
    summary.update(success=0.8771, success_convlab2=0.1229)
    (metrics / "dqn-human.json").write_text(json.dumps(summary))
    assert _headline_tool(*common, "--check").returncode == 1
    before = readme.read_text()
    assert _headline_tool(*common).returncode == 0
    after = readme.read_text()
    row = next(r for r in headline_rows(after) if r[1] == "`dqn-human`")
    assert row[2:] == ["0.877", "0.123", f"{TABLE1['dqn-human'][0]:.3f}"]
    assert headline_rows(after)[1:] == [r for r in headline_rows(before) if r[1] != "`dqn-human`"]
    assert after.split(START)[0] == before.split(START)[0]
    assert after.split(END)[1] == before.split(END)[1]

    (metrics / "gail-adv.json").unlink()
    done = _headline_tool(*common)
    assert done.returncode == 1 and "gail-adv.json: missing" in done.stderr
    assert readme.read_text() == after
