"""One seed of one agent × reward pair, as a picklable job: build the env, reward and human data
from the pipeline's artifacts, train (resumably), and evaluate the best checkpoint.

The train and evaluate stages fan these jobs out over seeds with :mod:`dpwa_cli.pipeline.executor`.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dpwa_cli.agents import registry
from dpwa_cli.agents.buffers import HumanData
from dpwa_cli.agents.checkpoint import (
    RESUME_FORMAT,
    RunFiles,
    StaleResume,
    load_checkpoint,
    load_discriminator,
    load_policy,
)
from dpwa_cli.agents.dqn import DQNConfig
from dpwa_cli.agents.evaluation import EnvFn, run_episodes
from dpwa_cli.agents.ppo import PPOConfig
from dpwa_cli.atomic import exchange, lock, scratch_dir, scratch_name, write_text
from dpwa_cli.data import tables
from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.goals import only_domains
from dpwa_cli.reward.model import RewardModel
from dpwa_cli.reward.wrappers import RewardMonitor
from dpwa_cli.sim.env import MultiWozEnv, SimResources

#: goal seeds of the final evaluation: outside the training and during-training ranges
FINAL_EVAL_SEED_BASE = 2_000_000
#: the summary keys of one evaluation that the eval metrics keep
EVAL_KEYS = ("success", "complete", "inform_f1", "book_rate", "turns", "system_actions",
             "return", "reward_monitor")


@dataclass(frozen=True)
class RunInputs:
    """The artifacts a run reads (paths, so a job pickles small and loads in its own process)."""

    db_dir: Path
    vocab: Path
    goal_model: Path
    train_table: Path
    reward_model: Path | None = None  # learned reward: r = r_Human + log D(s, a)
    monitor_model: Path | None = None  # reward model measured (not used) on evaluation dialogues
    init_policy: Path | None = None  # PPO family: the supervised warm start
    discriminator: Path | None = None  # GAIL/AIRL: the pre-trained discriminator
    success_criterion: str = "success"
    goal_domains: tuple[str, ...] = ()  # train and evaluate only on goals of these domains
    world: str | None = None  # the simulated world (dpwa_cli.sim.world); None: dpwa's own rules


@dataclass(frozen=True)
class SeedJob:
    """Train (or evaluate) seed ``seed`` of ``pair`` into ``out_dir``."""

    pair: str
    seed: int
    config: DQNConfig | PPOConfig
    out_dir: Path
    inputs: RunInputs
    resume: bool = True
    eval_seeds: tuple[int, ...] = field(default=())

    @property
    def spec(self) -> registry.PairSpec:
        """The pair's row (a look-up in the pairs table)."""
        return registry.pair_from_name(self.pair)


def human_data(table_path: Path) -> HumanData:
    """Human transitions (s, a, s', done) from an action-labelled table."""
    table = tables.read(table_path, with_action=True)
    return HumanData.from_arrays(
        np.array(tables.states(table)), np.array(table.column("action").to_numpy(), np.int64),
        np.array(tables.states(table, "next_state")),
        np.array(table.column("done").to_numpy(zero_copy_only=False)),
        source=str(table_path))


def make_env_fn(inputs: RunInputs) -> EnvFn:
    """A factory of fresh envs over resources loaded once (optionally with the reward monitor)."""
    resources = SimResources.load(inputs.db_dir, inputs.vocab, inputs.goal_model,
                                  world=inputs.world)
    if inputs.goal_domains:
        resources = replace(resources, goals=only_domains(resources.goals, inputs.goal_domains))
    monitor = _reward_model(inputs.monitor_model) if inputs.monitor_model else None

    def env_fn(_seed: int):
        env = MultiWozEnv(resources=resources, success_criterion=inputs.success_criterion)
        if monitor is not None:
            return RewardMonitor(env, monitor)
        return env

    return env_fn


def _reward_model(path: Path):
    return RewardModel.load(path)


def train_seed(job: SeedJob) -> dict:
    """Train one seed under its lock (a second trainer of the same seed is refused).

    An *interrupted* run resumes from ``out_dir``/resume.pt. A finished run, or one saved with
    other settings, is retrained afresh (DVC only re-runs a finished stage when something it
    depends on has changed) by :func:`train_protected`: beside the old one, which it replaces
    only when complete."""
    out_dir = Path(job.out_dir)
    with lock(out_dir, f"a trainer of {job.pair} seed {job.seed}"):
        run = _trainer(job)
        return train_protected(out_dir, run, resume=job.resume)


def _trainer(job: SeedJob):
    """``run(out_dir, resume) -> summary`` for ``job`` (env, reward and human data loaded once)."""
    spec = job.spec
    inp = job.inputs
    env_fn = make_env_fn(inp)
    reward_fn = _reward_model(inp.reward_model).log_d if spec.reward_model else None
    human = human_data(inp.train_table)
    kwargs = {}
    if spec.needs_init_policy:
        _, payload = load_policy(_required(inp.init_policy, "init_policy", job.pair))
        kwargs["init_policy"] = payload["state_dict"]
    if spec.uses_discriminator_init:
        kwargs["discriminator_init"] = load_discriminator(
            _required(inp.discriminator, "discriminator", job.pair), spec.ppo_reward)

    def run(out_dir: Path, resume: bool) -> dict:
        return registry.train_run(spec, job.seed, job.config, out_dir, env_fn,
                                  reward_fn=reward_fn, human=human, resume=resume, **kwargs)

    return run


def staging_dirs(out_dir: Path) -> tuple[Path, Path, Path]:
    """(new, old, marker): where a retraining of ``out_dir`` runs, where the run it replaces
    waits (systems without an atomic exchange), and the swap's marker file; all in the scratch
    directory, outside the DVC outputs."""
    base = scratch_dir(out_dir.parent) / "runs" / scratch_name(out_dir)
    return tuple(base.with_name(f"{base.name}.{ext}") for ext in ("new", "old", "swap"))


def train_protected(out_dir: Path, run, resume: bool = True) -> dict:
    """``run(out_dir, resume)`` without ever losing a finished policy (call it under
    :func:`~dpwa_cli.atomic.lock`).

    An interrupted run resumes in place; an empty or missing ``out_dir`` trains in place; any
    other (a finished run, one of other settings, ``resume=False`` over existing files) trains
    in a staging directory (itself resumable after a kill) that replaces ``out_dir`` only when
    complete, in one atomic exchange; :func:`recover` completes a swap a kill cut short."""
    out_dir = Path(out_dir)
    new, _, marker = staging_dirs(out_dir)
    recover(out_dir)
    files = RunFiles(out_dir)
    if resume and files.resume.exists() and not _finished(files):
        try:
            return run(out_dir, True)
        except StaleResume:
            pass
    if not out_dir.is_dir() or not any(out_dir.iterdir()):
        return run(out_dir, False)
    result = None
    if resume and RunFiles(new).resume.exists():
        try:
            result = run(new, True)
        except StaleResume:
            pass
    if result is None:
        shutil.rmtree(new, ignore_errors=True)
        result = run(new, False)
    write_text(marker, f"{new.stat().st_ino}\n")  # identifies the new run's directory
    _finish_swap(out_dir, int(marker.read_text()))
    return result


def recover(out_dir: Path) -> None:
    """Finish a swap of :func:`train_protected` that a kill interrupted (call under the lock)."""
    out_dir = Path(out_dir)
    marker = staging_dirs(out_dir)[2]
    if marker.exists():
        try:
            inode = int(marker.read_text())
        except ValueError:
            raise DpwaError(f"{marker}: corrupt swap marker of {out_dir}; delete it") from None
        _finish_swap(out_dir, inode)


def _finish_swap(out_dir: Path, inode: int) -> None:
    """Put the staged run (directory ``inode``) at ``out_dir``, then delete the old run: an
    exchange where the system has one, else two renames (``out_dir`` -> old, new -> ``out_dir``);
    each step is repeated safely after a kill."""
    new, old, marker = staging_dirs(out_dir)
    if not (out_dir.exists() and out_dir.stat().st_ino == inode):  # not yet in place
        if new.exists() and new.stat().st_ino == inode:
            if out_dir.exists() and not exchange(new, out_dir):
                shutil.rmtree(old, ignore_errors=True)
                os.replace(out_dir, old)
            if not out_dir.exists():
                os.replace(new, out_dir)
        elif not out_dir.exists() and old.exists():  # the staged run is gone: keep the old one
            os.replace(old, out_dir)
    shutil.rmtree(new, ignore_errors=True)  # after an exchange: the old run
    shutil.rmtree(old, ignore_errors=True)
    marker.unlink()


def _finished(files: RunFiles) -> bool:
    return files.resume.exists() and bool(load_checkpoint(files.resume, RESUME_FORMAT)
                                          .get("finished"))


def evaluate_seed(job: SeedJob, wrap: Callable[[Any], Any] | None = None) -> dict:
    """The best checkpoint of one seed on ``job.eval_seeds`` (fresh goals); ``wrap`` wraps the
    evaluation env (the evaluate stage's dialogue recorder), and must not change what it plays."""
    files = RunFiles(job.out_dir)
    if not files.best.exists():
        with lock(job.out_dir, f"a trainer of {job.pair} seed {job.seed}"):
            recover(job.out_dir)  # a retraining killed while it moved in
    if not files.best.exists():
        raise DpwaError(f"{files.best}: no trained policy (run `dvc repro train@{job.pair}`)")
    policy, payload = load_policy(files.best)
    env = make_env_fn(job.inputs)(0)
    result = run_episodes(policy, wrap(env) if wrap else env, job.eval_seeds)
    return {"frames": payload.get("frames"), **{k: result.get(k) for k in EVAL_KEYS}}


def final_eval_seeds(n: int) -> tuple[int, ...]:
    """Goal seeds of the final evaluation (distinct from training and model-selection goals)."""
    return tuple(FINAL_EVAL_SEED_BASE + i for i in range(n))


def summarise(per_seed: dict[str, dict]) -> tuple[dict, dict]:
    """Mean and (population) std over seeds of each metric; None where no seed has a value."""
    mean, std = {}, {}
    keys = sorted({k for m in per_seed.values() for k in m if k != "frames"})
    for key in keys:
        values = [m[key] for m in per_seed.values() if m.get(key) is not None]
        mean[key] = float(np.mean(values)) if values else None
        std[key] = float(np.std(values)) if values else None
    return mean, std


def _required(path: Path | None, what: str, pair: str) -> Path:
    if path is None:
        raise DpwaError(f"{pair}: needs {what} (the pretrain stage's output)")
    if not Path(path).exists():
        raise DpwaError(f"{path}: {what} not found (run `dvc repro pretrain`)")
    return Path(path)
