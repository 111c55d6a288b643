"""What every trainer (dqn.py, ppo.py) does around its own learning: evaluate the greedy policy on
the fixed evaluation goals, append the learning curve, keep the best (and at the end the last)
policy checkpoint, save the resume state, and resume from it (file layout: checkpoint.RunFiles).

A trainer keeps one :class:`RunRecord` and calls :meth:`RunRecord.resume` once and
:meth:`RunRecord.evaluate` at each evaluation point; what it saves beyond the shared keys (its
counters, networks, optimisers, buffers) it passes in, and it restores those itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import numpy as np

from dpwa_cli.agents.checkpoint import (
    RESUME_FORMAT,
    RunFiles,
    better,
    load_resume,
    save_checkpoint,
    save_policy,
)
from dpwa_cli.agents.evaluation import PolicyFn, RunningMeans, eval_goal_seeds, run_episodes
from dpwa_cli.curves import write_curve


class RunRecord:
    """The learning curve, best and last evaluations and checkpoints of one run (one agent,
    reward and seed) in ``out_dir``; ``identity`` (with its ``seed``) and ``config`` are stored
    in resume.pt, and a resume with other values is refused (checkpoint.load_resume)."""

    def __init__(self, out_dir: Path, algorithm: str, config, identity: Mapping,
                 eval_env: gym.Env):
        self.files = RunFiles(out_dir)
        self.algorithm, self.config, self.identity = algorithm, config, dict(identity)
        self.eval_env, self.eval_seeds = eval_env, eval_goal_seeds(config.eval_episodes)
        self.curve: list[dict] = []
        self.best: dict | None = None
        self.last: dict | None = None

    def resume(self) -> dict | None:
        """The saved resume state (its curve and best are taken over), or None if there is none."""
        saved = load_resume(self.files, self.config, self.identity)
        if saved is not None and not saved["finished"]:
            self.curve, self.best = saved["curve"], saved["best"]
        return saved

    def summary(self, frame: int) -> dict:
        """What ``train`` returns: the best and the last evaluation."""
        return {"seed": self.identity["seed"], "frames": frame, "best": self.best,
                "last": self.last}

    def evaluate(self, policy: PolicyFn, policy_state: Mapping, frame: int, episodes: int,
                 stats: RunningMeans, finished: bool, *, rng: np.random.Generator,
                 counters: Mapping, state: Mapping, extra: Mapping | None = None) -> None:
        """Evaluate ``policy`` (whose weights are ``policy_state``) at ``frame``: a curve row
        (evaluation, the ``stats`` means since the last row, then ``extra`` columns), best.pt if
        it is the best so far, last.pt if ``finished``, and resume.pt: the shared keys, the
        trainer's ``counters``, ``rng``'s state, then its ``state`` (networks, buffers, ...)."""
        self.last = {"frames": frame, **run_episodes(policy, self.eval_env, self.eval_seeds)}
        self.curve.append({"frames": frame, "episodes": episodes,
                           **{k: v for k, v in self.last.items()
                              if k not in ("frames", "episodes")},
                           **stats.means(), **(extra or {})})
        stats.reset()
        if better(self.last, self.best):
            self.best = self.last
            save_policy(self.files.best, policy_state, self.algorithm, frame, self.best)
        write_curve(self.files.curve, self.curve)
        if finished:
            save_policy(self.files.last, policy_state, self.algorithm, frame, self.last)
        save_checkpoint(self.files.resume, {
            "format": RESUME_FORMAT, "config": asdict(self.config), **self.identity,
            "finished": finished, "summary": self.summary(frame), "frame": frame, **counters,
            "curve": self.curve, "best": self.best, "rng": rng.bit_generator.state, **state})
