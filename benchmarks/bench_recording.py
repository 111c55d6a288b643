"""What recording every dialogue (dpwa_cli/failures: the per-dialogue table and its causes)
costs the final evaluation: the same episodes through the env with and without the recorder,
interleaved in one run, the ratio of the medians reported (the machine is noisy).

    python benchmarks/bench_recording.py [--dialogues 300] [--repeats 5] [--world paper]

Runs on the tests' tiny world (tests/fixtures/tiny_world.py) with a seeded random policy, so
it needs no pipeline artifacts; the numbers it prints are the only claim it supports.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dpwa_cli.agents.evaluation import run_episodes  # noqa: E402
from dpwa_cli.failures.record import DialogueRecorder  # noqa: E402
from dpwa_cli.sim.env import MultiWozEnv  # noqa: E402
from dpwa_cli.sim.worlds import get_world  # noqa: E402
from tests.fixtures.tiny_world import tiny_resources  # noqa: E402


def _policy(n_actions: int):
    rng = np.random.default_rng(0)
    return lambda _obs: int(rng.integers(n_actions))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dialogues", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--world", default="paper")
    args = ap.parse_args()
    res = replace(tiny_resources(goal_model=True), world=get_world(args.world))
    seeds = list(range(args.dialogues))
    times: dict[str, list[float]] = {"plain": [], "recorded": []}
    for _ in range(args.repeats):
        for kind in ("plain", "recorded"):
            env = MultiWozEnv(resources=res)
            env = DialogueRecorder(env) if kind == "recorded" else env
            start = time.perf_counter()
            result = run_episodes(_policy(len(res.vocab)), env, seeds)
            times[kind].append(time.perf_counter() - start)
        assert result["episodes"] == args.dialogues
    plain, recorded = (statistics.median(times[k]) for k in ("plain", "recorded"))
    print(f"{args.dialogues} dialogues × {args.repeats} repeats, {args.world} world: "
          f"plain {plain:.3f} s, recorded {recorded:.3f} s (medians); "
          f"recorded / plain = {recorded / plain:.3f}")


if __name__ == "__main__":
    main()
