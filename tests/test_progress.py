"""Progress of long work, read from what the trainers write (dpwa_cli/pipeline/progress.py):
the seeds' states and rates, ``dpwa status`` during a run (a seed cut mid-run, one finished,
one waiting) and after it, the train watch's plain and rich lines, and that a watched run
writes byte for byte what an unwatched one does. The DQN trainer on the toy dialogue env."""

from __future__ import annotations

import io
import os
from dataclasses import replace
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from dpwa_cli.agents import dqn
from dpwa_cli.cli import app
from dpwa_cli.layout import PAIRS, Layout
from dpwa_cli.pipeline.progress import (
    SeedWatch,
    pair_status,
    read_seed,
    run_eta,
    status_table,
)
from dpwa_cli.pipeline.status import pipeline_status
from tests.fixtures.toy import DQN_TOY, ToyDialogue, toy_env
from tests.helpers import repo_params

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("one_thread")]
BUDGET = 600
CONFIG = replace(DQN_TOY, max_frames=BUDGET, eval_every=200, eval_episodes=5)


class Cut(ToyDialogue):
    """Raises after ``steps`` steps: a training process stopped mid-run."""

    def __init__(self, steps: int):
        super().__init__()
        self.left = steps

    def step(self, action):
        self.left -= 1
        if self.left < 0:
            raise KeyboardInterrupt("stopped")
        return super().step(action)


def _train(out: Path, seed: int, cut: int | None = None) -> None:
    def env_fn(s: int):
        return Cut(cut) if cut is not None and s == seed else toy_env(s)

    if cut is None:
        dqn.train(env_fn, CONFIG, seed, out)
        return
    with pytest.raises(KeyboardInterrupt):
        dqn.train(env_fn, CONFIG, seed, out)


def test_read_seed_rates_from_the_curve_and_best_times(tmp_path: Path) -> None:
    d = tmp_path / "seed0"
    d.mkdir()
    (d / "curve.tsv").write_text("frames\tsuccess\treturn\n0\t0.5\t1\n200\t0.2\t0\n400\t0.1\t0\n")
    (d / "best.pt").write_bytes(b"")  # written at frame 0, the best row
    os.utime(d / "best.pt", (1000.0, 1000.0))
    os.utime(d / "curve.tsv", (1008.0, 1008.0))
    s = read_seed(d, 0, BUDGET)
    assert (s.state, s.frames, s.success, s.rate, s.remaining) == ("in flight", 400, 0.1, 50.0,
                                                                   200)
    assert run_eta([pair_status("p", {0: d, 1: tmp_path / "seed1"}, BUDGET)]) == (800, 50.0, 16.0)
    (d / "last.pt").write_bytes(b"")  # finished: between stages, the done seeds' rates count
    (d / "curve.tsv").write_text("frames\tsuccess\treturn\n0\t0.5\t1\n600\t0.1\t0\n")
    os.utime(d / "curve.tsv", (1012.0, 1012.0))
    assert read_seed(d, 0, BUDGET).state == "done"
    assert run_eta([pair_status("p", {0: d, 1: tmp_path / "seed1"}, BUDGET)], workers=2) == (
        600, 100.0, 6.0)
    (d / "curve.tsv").write_text("frames\tsuccess\treturn\n0\t0.5\t1\n400\t0.6\t0\n")
    assert read_seed(d, 0, BUDGET).rate is None  # the best is the latest: one time known
    (d / "curve.tsv").write_text("frames\tsucc")  # unreadable: not started, never an error
    assert read_seed(d, 0, BUDGET).state == "waiting"


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> tuple[Layout, dict]:
    """A project whose dqn-human pair has seed 0 finished, seed 1 stopped after 450 steps (its
    curve at 400 frames), seed 2 not started."""
    layout = Layout(tmp_path_factory.mktemp("status"))
    p = repo_params()
    p["train"].update(seeds=3, frames=BUDGET)
    (layout.root / "params.yaml").write_text(yaml.safe_dump(p))
    (layout.root / "dvc.yaml").write_text("stages: {}\n")
    _train(layout.seed_dir("dqn-human", 0), 0)
    _train(layout.seed_dir("dqn-human", 1), 1, cut=450)
    return layout, p


def test_status_during_a_run(project, monkeypatch) -> None:
    layout, p = project
    pairs = pipeline_status(p, layout)
    assert [s.pair for s in pairs] == list(PAIRS)
    dqn_human = pairs[0]
    assert [s.state for s in dqn_human.seeds] == ["done", "in flight", "waiting"]
    assert dqn_human.seeds[0].frames == BUDGET and dqn_human.seeds[1].frames == 400
    assert all(s.state == "waiting" for pair in pairs[1:] for s in pair.seeds)
    left, _, _ = run_eta(pairs)
    assert left == 3 * BUDGET * len(PAIRS) - BUDGET - 400
    monkeypatch.chdir(layout.root)
    result = CliRunner().invoke(app, ["status"], terminal_width=160, env={"COLUMNS": "160"})
    assert result.exit_code == 0, result.output
    row = next(line for line in result.output.splitlines() if "dqn-human" in line)
    cells = [c.strip() for c in row.split("│")[1:-1]]
    success = dqn_human.seeds[1].success
    assert cells[:4] == ["dqn-human", "1/3", f"1: 400/600 {success:.3f}", "1"]
    assert f"run: {BUDGET + 400:,} of {3 * BUDGET * len(PAIRS):,} frames" in result.output


def test_status_after_the_run(project, tmp_path: Path) -> None:
    layout, p = project
    _train(layout.seed_dir("dqn-human", 1), 1)  # resumes from the stop
    _train(layout.seed_dir("dqn-human", 2), 2)
    pairs = pipeline_status(p, layout)
    assert [s.state for s in pairs[0].seeds] == ["done"] * 3
    table = status_table([pairs[0]])
    assert table.caption == f"run: {3 * BUDGET:,} of {3 * BUDGET:,} frames; done"


def test_watch_lines_and_a_watched_run_writes_the_same_bytes(tmp_path: Path) -> None:
    stream = io.StringIO()
    with SeedWatch("dqn-toy", {5: tmp_path / "watched"}, BUDGET, poll=0.01, plain_every=0,
                   stream=stream, tty=False):
        dqn.train(toy_env, CONFIG, 5, tmp_path / "watched")
    dqn.train(toy_env, CONFIG, 5, tmp_path / "alone")
    for name in ("curve.tsv", "best.pt", "last.pt", "resume.pt"):
        assert (tmp_path / "watched" / name).read_bytes() == \
            (tmp_path / "alone" / name).read_bytes(), name
    lines = stream.getvalue().splitlines()
    assert lines and all(line.startswith("dqn-toy seed 5: frames ") for line in lines)
    frames = [int(line.split("frames ")[1].split("/")[0].replace(",", "")) for line in lines]
    assert frames == sorted(frames) and set(frames) <= {0, 200, 400, 600}
    assert lines[-1].endswith("done") and f"{BUDGET:,}/{BUDGET:,}" in lines[-1]
    assert sum(line.endswith("done") for line in lines) == 1  # a finished seed is said once

    stream = io.StringIO()  # on a terminal: rich bars, the same fields
    with SeedWatch("dqn-toy", {5: tmp_path / "watched", 6: tmp_path / "none"}, BUDGET,
                   stream=stream, tty=True):
        pass
    text = stream.getvalue()
    assert "dqn-toy seed 5" in text and "600/600" in text and "done" in text
    assert "dqn-toy seed 6" in text and "waiting" in text
