"""The train stage's logic: resolve a pair into its config and inputs, and fan its seeds out.

Per seed: ``<pair dir>/seed<k>/`` with curve.tsv, best.pt, last.pt and resume.pt; an interrupted
run continues from resume.pt (the outputs are DVC ``persist``).
"""

from __future__ import annotations

import contextlib
from dataclasses import replace
from pathlib import Path

from dpwa_cli import metrics, params, params_schema
from dpwa_cli.agents import registry
from dpwa_cli.configs import from_mapping
from dpwa_cli.errors import DpwaError, shown
from dpwa_cli.layout import REWARD_MODELS, TRANSFER_GROUP, Layout, seed_dir_name
from dpwa_cli.pipeline.executor import run_jobs
from dpwa_cli.pipeline.progress import SeedWatch
from dpwa_cli.pipeline.runs import RunInputs, SeedJob, train_seed
from dpwa_cli.sim.world import get_world, goal_model_name


def build_config(cls, values: dict, group: str):
    """The ``group`` params as a validated config (one-line errors name the key)."""
    config = from_mapping(cls, values, f"params.yaml: {group}")
    config.validate()
    return config


def config_for(p: dict, spec: registry.PairSpec):
    """The pair's finished config, built here only: its algorithm's params group (``dqn``,
    ``ppo``), overlaid key by key by its variant's group (``gail``, ``airl``, ``supervised``),
    with the ``train`` budget and the fields the pair fixes (``pairs.yaml``'s settings).

    The frame budget is ``train.frames`` unless the algorithm's group (``ppo.frames``) or the
    variant's (``transfer.frames``) sets its own (null: the one before): the PPO family's curves
    and the DQN family's flatten at different frame counts, and only the pairs of a group depend
    on it, so changing it re-runs no other pair. The transfer study's group gives the budget
    only (its goal domains are the run's inputs, :func:`inputs_for`)."""
    values = dict(params.get(p, spec.algorithm, kind=dict))
    frames = values.pop("frames", None)
    group = spec.algorithm
    if spec.variant != spec.algorithm:
        overlay = dict(params.get(p, spec.variant, default={}, kind=dict))
        if spec.transfer:
            overlay = {"frames": overlay.get("frames")}
        if (own := overlay.pop("frames", None)) is not None:
            frames = own
        if overlay:
            values.update(overlay)
            group = spec.variant
    budget = {"max_frames": int(frames) if frames is not None else
              params.get(p, "train.frames", kind=int),
              "eval_every": params.get(p, "train.eval_every", kind=int),
              "eval_episodes": params.get(p, "train.eval_episodes", kind=int)}
    config = from_mapping(registry.ALGORITHMS[spec.algorithm].config, values,
                          f"params.yaml: {group}")
    config = replace(config, **budget, **dict(spec.settings))
    config.validate()
    return config


def world_inputs(p: dict, world: str, layout: Layout) -> dict:
    """The world a run plays in and the goal model it samples from (``goals.model``)."""
    w = get_world(world, "train.world")
    name = goal_model_name(w, params.get(p, "goals.model", default="world", kind=str))
    return {"world": w.name, "goal_model": layout.goal_model(name)}


def env_inputs(p: dict, layout: Layout, world: str | None = None) -> RunInputs:
    """What every run and baseline plays with: the DB, vocabulary, world (``world``, default
    ``train.world``) and its goal model, the human table and the reward monitor."""
    monitor_name = params.get(p, "train.monitor_reward", default=None)
    monitor = layout.reward_model(monitor_name) if monitor_name else None
    if monitor is not None and not monitor.exists():
        raise DpwaError(f"{monitor}: train.monitor_reward model not built "
                        f"(run `dvc repro reward@{monitor_name}`)")
    return RunInputs(
        db_dir=layout.db_dir,
        vocab=layout.vocab,
        **world_inputs(p, world or params.get(p, "train.world", default="paper", kind=str),
                       layout),
        train_table=layout.vocab_table("train"),
        monitor_model=monitor,
        success_criterion=params.get(p, "train.success_criterion", kind=str),
    )


def inputs_for(p: dict, spec: registry.PairSpec, layout: Layout,
               world: str | None = None) -> RunInputs:
    """:func:`env_inputs` plus the pair's own artifacts (reward model, warm start,
    discriminator) and, for a transfer pair, its goal domains."""
    reward = None
    if spec.reward_model:
        reward = layout.reward_model(REWARD_MODELS[spec.reward_model])
        if not reward.exists():
            raise DpwaError(f"{reward}: reward model not built "
                            f"(run `dvc repro reward@{REWARD_MODELS[spec.reward_model]}`)")
    return replace(
        env_inputs(p, layout, world),
        reward_model=reward,
        init_policy=layout.warm_start if spec.needs_init_policy else None,
        discriminator=(layout.discriminator(spec.ppo_reward)
                       if spec.uses_discriminator_init else None),
        goal_domains=(tuple(params.get(p, f"{TRANSFER_GROUP}.domains", kind=list))
                      if spec.transfer else ()),
    )


def jobs_for(p: dict, pair: str, seeds: list[int], layout: Layout,
             pair_dir: Path | None = None, resume: bool = True) -> list[SeedJob]:
    """One job per seed of ``pair``, training into ``pair_dir``/seed<k> (default: the
    pipeline's directory of the pair)."""
    spec = registry.pair_from_name(pair)
    config = config_for(p, spec)
    inputs = inputs_for(p, spec, layout)
    pair_dir = Path(pair_dir) if pair_dir is not None else layout.pair_dir(pair)
    return [SeedJob(pair, seed, config, pair_dir / seed_dir_name(seed), inputs, resume)
            for seed in seeds]


def seeds_from(p: dict, override: str | None = None) -> list[int]:
    """``train.seeds`` (a list, or a count n meaning 0..n-1), or a comma list from the CLI."""
    raw = override if override is not None else params.get(p, "train.seeds")
    if isinstance(raw, str):
        try:
            raw = [int(s) for s in raw.split(",") if s.strip()]
        except ValueError:
            raw = None
        if not raw or min(raw) < 0 or len(set(raw)) != len(raw):
            raise DpwaError(f"--seeds {shown(override)}: expected distinct non-negative integers, "
                            "comma-separated (e.g. 0,1,2)")
        params_schema.check("train.seeds", raw, f"--seeds {shown(override)}")  # torch's range
    if isinstance(raw, int) and not isinstance(raw, bool):
        raw = list(range(raw))
    if not isinstance(raw, list) or not raw or not all(isinstance(s, int) for s in raw):
        raise DpwaError(f"params.yaml: train.seeds must be a count or a list of integers, got {shown(raw)}")
    return raw


def execution(p: dict, workers: int | None = None) -> dict:
    """How seeds run (``execution`` group: no stage depends on it, so it never re-runs one)."""
    return {"executor": params.get(p, "execution.executor", default="local", kind=str),
            "workers": workers or params.get(p, "execution.workers", default=1, kind=int)}


def train_pair(p: dict, pair: str, layout: Layout, *, seeds: list[int] | None = None,
               workers: int | None = None, pair_dir: Path | None = None,
               executor: str | None = None, progress: bool = True) -> dict:
    """Train every seed of ``pair`` into ``pair_dir`` (default: the pipeline's); returns
    {seed: summary}."""
    jobs = jobs_for(p, pair, seeds or seeds_from(p), layout, pair_dir)
    how = execution(p, workers)
    # per-seed progress read from the seeds' curves (it writes nothing, so changes nothing)
    with SeedWatch(pair, {job.seed: job.out_dir for job in jobs}, jobs[0].config.max_frames) \
            if progress else contextlib.nullcontext():
        results = run_jobs(train_seed, jobs, executor=executor or how["executor"],
                           workers=how["workers"], log_dir=jobs[0].out_dir.parent / "submitit",
                           progress=False, label=f"train {pair}")
    return {str(job.seed): result for job, result in zip(jobs, results, strict=True)}


def run(p: dict, pair: str, layout: Layout, out: Path | None = None,
        metrics_path: Path | None = None, seeds: list[int] | None = None,
        workers: int | None = None, progress: bool = True) -> dict:
    """The train@<pair> stage: every seed into ``out`` (default: the pair's directory), and the
    per-seed summaries into ``metrics_path``; returns {seed: summary}."""
    summary = train_pair(p, pair, layout, seeds=seeds, workers=workers, pair_dir=out,
                         progress=progress)
    metrics.write(metrics_path or layout.train_metrics(pair), {"pair": pair, "seeds": summary})
    return summary
