"""`dpwa simulate --dialogues N` for any N (issue 24 item 8): episode seeds are drawn one at a
time and each dialogue's metrics summed as it ends, so a run holds no list of N anything; Ctrl-C
prints the means so far in one line and exits 130."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
from pathlib import Path

from dpwa_cli.data.convlab import save_split
from dpwa_cli.sim.session import (
    EpisodeMetrics,
    RunningMetrics,
    aggregate,
    episode_seeds,
    iter_episode_seeds,
)
from tests.fixtures.tiny_world import TABLES, tiny_split, tiny_vocab
from tests.helpers import write_project

#: the probe's request: more dialogues than any list could hold
HUGE = 99999999999999999999999

#: an act-level agent that presses Ctrl-C (SIGINT to its own process) in its fourth dialogue
INTERRUPTER = """
import os
import signal


class Interrupter:
    dialogues = 0

    def reset(self):
        Interrupter.dialogues += 1
        if Interrupter.dialogues == 4:
            os.kill(os.getpid(), signal.SIGINT)

    def respond(self, user_act):
        return {"general-reqmore": [["none", "none"]]}
"""


def _episode(rng: random.Random) -> EpisodeMetrics:
    maybe = lambda: rng.random() if rng.random() < 0.7 else None  # noqa: E731
    return EpisodeMetrics(success=rng.random() < 0.5, complete=rng.random() < 0.5,
                          inform_precision=maybe(), inform_recall=maybe(), inform_f1=maybe(),
                          book_rate=maybe(), turns=rng.randrange(2, 40),
                          system_actions=rng.randrange(1, 20), malformed=rng.randrange(3),
                          capped=rng.random() < 0.1)


def test_running_means_are_the_aggregates_bit_for_bit() -> None:
    rng = random.Random(7)
    episodes = [_episode(rng) for _ in range(500)]
    running = RunningMetrics()
    for e in episodes:
        running.add(e)
    assert running.result() == aggregate(list(episodes)) == aggregate(iter(episodes))


def test_episode_seeds_stream_without_a_list() -> None:
    seeds = iter_episode_seeds(3, HUGE)  # a list of HUGE seeds could never be built
    assert [next(seeds) for _ in range(5)] == episode_seeds(3, 5)


def _default_sigint() -> None:
    """The child starts with SIGINT's default action, as from a terminal: an ignored SIGINT is
    inherited through exec (DVC's stage runner ignores it while a command runs, and may leave it
    so in the test process), and Python then installs no KeyboardInterrupt handler at all."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_simulate_any_count_and_ctrl_c_says_one_line(tmp_path: Path) -> None:
    root = tmp_path / "project"
    root.mkdir()
    write_project(root, TABLES, tiny_vocab())
    save_split(tiny_split(), root / "goals.json.zip")
    (tmp_path / "agents").mkdir()
    (tmp_path / "agents/interrupter.py").write_text(INTERRUPTER)
    done = subprocess.run(
        [sys.executable, "-m", "dpwa_cli.cli", "simulate", "--agent", "interrupter:Interrupter",
         "--agent-path", str(tmp_path / "agents"), "--goal-split", "goals.json.zip",
         "--dialogues", str(HUGE), "--turn-timeout", "0"],
        cwd=root, capture_output=True, text=True, timeout=120, preexec_fn=_default_sigint)
    assert done.returncode == 130, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert lines[0].startswith(f"interrupted after 3 of {HUGE:,} dialogues: success ")
    assert "complete" in lines[0] and "turns" in lines[0]
