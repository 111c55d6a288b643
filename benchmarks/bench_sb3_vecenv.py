"""SB3 PPO frames per second on three VecEnvs of the same n dialogues, timed in one run.

* ``dpwa_vec_env``: the batched simulator behind SB3's VecEnv API (dpwa_cli/sim/sb3.py), one
  process;
* ``DummyVecEnv``: n :class:`~dpwa_cli.sim.env.MultiWozEnv` stepped one after the other;
* ``SubprocVecEnv``: n MultiWozEnv, one process each (forked).

All three are wrapped in ``VecMonitor`` and trained by the same PPO (``n_steps`` per env, the
same seed and network, one torch thread), after a warm-up run of each that fills the
simulator's memo caches; the runs alternate ``--repeats`` times (the order rotating) and the table reports each
VecEnv's median frames/s and its ratio to ``DummyVecEnv`` (the machine is noisy: compare the
ratios). A second column times the VecEnv alone (``step`` with uniformly random actions, no
learner), the part of a PPO frame the three differ in. The env is the paper's world built from the mirror, as in bench_env.py.

    PYTHONPATH=.:benchmarks python benchmarks/bench_sb3_vecenv.py [--n 8] [--frames 8192]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from bench_env import MIRROR, build
from rich.console import Console
from rich.table import Table
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecMonitor

from dpwa_cli.sim.env import MultiWozEnv, SimResources
from dpwa_cli.sim.sb3 import dpwa_vec_env

KINDS = ("dpwa_vec_env", "DummyVecEnv", "SubprocVecEnv")


def make(kind: str, n: int, res: SimResources) -> VecEnv:
    """A monitored VecEnv of ``n`` dialogues of ``kind``."""
    if kind == "dpwa_vec_env":
        return dpwa_vec_env(n, resources=res)
    fns = [lambda: MultiWozEnv(resources=res) for _ in range(n)]
    env = DummyVecEnv(fns) if kind == "DummyVecEnv" else SubprocVecEnv(fns, start_method="fork")
    return VecMonitor(env, info_keywords=("is_success",))


def frames_per_second(kind: str, n: int, res: SimResources, frames: int, n_steps: int) -> float:
    """SB3 PPO's frames/s over ``frames`` frames on a fresh VecEnv of ``kind`` (learn() only)."""
    env = make(kind, n, res)
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=n_steps * n // 4, n_epochs=4,
                seed=0, device="cpu")
    t = time.perf_counter()
    model.learn(total_timesteps=frames)
    secs = time.perf_counter() - t
    env.close()
    return model.num_timesteps / secs


def step_frames_per_second(kind: str, n: int, res: SimResources, frames: int) -> float:
    """Frames/s of ``VecEnv.step`` alone on ``kind``, uniformly random actions (no learner)."""
    env = make(kind, n, res)
    env.reset()
    rng = np.random.default_rng(0)
    steps = max(frames // n, 1)
    t = time.perf_counter()
    for _ in range(steps):
        env.step(rng.integers(0, len(res.vocab), n))
    secs = time.perf_counter() - t
    env.close()
    return steps * n / secs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mirror", type=Path, default=MIRROR)
    parser.add_argument("--world", choices=("paper", "convlab2", "dpwa"), default="paper")
    parser.add_argument("--n", type=int, default=8, help="dialogues (envs) per VecEnv")
    parser.add_argument("--frames", type=int, default=8192, help="PPO frames per timed run")
    parser.add_argument("--n-steps", type=int, default=128, help="PPO rollout steps per env")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    console = Console(width=max(Console().width, 110))
    res = build(args.mirror, args.world)
    for kind in KINDS:  # warm-up: memo caches, forks, torch
        frames_per_second(kind, args.n, res, args.n * args.n_steps, args.n_steps)
    rates: dict[str, list[float]] = {k: [] for k in KINDS}
    steps: dict[str, list[float]] = {k: [] for k in KINDS}
    for r in range(args.repeats):
        for kind in KINDS[r % 3:] + KINDS[:r % 3]:  # each kind first in turn (a drifting load)
            rates[kind].append(frames_per_second(kind, args.n, res, args.frames, args.n_steps))
            steps[kind].append(step_frames_per_second(kind, args.n, res, args.frames))
    base = statistics.median(rates["DummyVecEnv"])
    step_base = statistics.median(steps["DummyVecEnv"])
    table = Table(title=f"SB3 PPO on {args.n} dialogues ({args.world} world), {args.frames:,} "
                        f"frames per run, median of {args.repeats}")
    for col in ("VecEnv", "PPO frames/s", "runs", "vs Dummy", "step-only frames/s", "vs Dummy "):
        table.add_column(col, justify="left" if col == "VecEnv" else "right")
    for kind in KINDS:
        med, step_med = statistics.median(rates[kind]), statistics.median(steps[kind])
        table.add_row(kind, f"{med:,.0f}", " ".join(f"{r:,.0f}" for r in rates[kind]),
                      f"{med / base:.2f}x", f"{step_med:,.0f}", f"{step_med / step_base:.2f}x")
    console.print(table)


if __name__ == "__main__":
    main()
