"""Stage `train@<agent>-<reward>`: train every seed of one agent × reward pair.

Per seed: ``models/policy/<pair>/seed<k>/`` with curve.tsv, best.pt, last.pt and resume.pt; an
interrupted run continues from resume.pt (the outputs are DVC ``persist``).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from dpwa_cli import metrics, params
from dpwa_cli.agents import registry
from dpwa_cli.agents.dqn import DQNConfig
from dpwa_cli.agents.executor import run_jobs
from dpwa_cli.agents.ppo import PPOConfig
from dpwa_cli.agents.runs import RunInputs, SeedJob, parse_pair, train_seed
from dpwa_cli.configs import from_mapping
from dpwa_cli.errors import DpwaError, exit_on_error
from dpwa_cli.sim.world import get_world, goal_model_name

#: learned reward name -> reward model directory under models/reward
REWARD_MODELS = {
    "gan-vae": "gan-vae-full",
    "gan-ae": "gan-ae-full",
    "gan-vae-nohotel": "gan-vae-nohotel",
    "gan-vae-full-factored": "gan-vae-fullfactored",
}
#: PPO-family agents whose params group overrides the `ppo` group
PPO_GROUPS = {"ppo": None, "gail": "gail", "airl": "airl", "supervised": "supervised"}


def _build(cls, values: dict, group: str):
    """The ``group`` params as a validated config (one-line errors name the key)."""
    config = from_mapping(cls, values, f"params.yaml: {group}")
    config.validate()
    return config


def config_for(p: dict, spec: registry.PairSpec) -> DQNConfig | PPOConfig:
    """The algorithm's params group, with the `train` budget (frames, evaluation) applied."""
    budget = {"max_frames": params.get(p, "train.frames", kind=int),
              "eval_every": params.get(p, "train.eval_every", kind=int),
              "eval_episodes": params.get(p, "train.eval_episodes", kind=int)}
    if spec.algorithm == "dqn":
        config = _build(DQNConfig, dict(params.get(p, "dqn", kind=dict)), "dqn")
    else:
        values = dict(params.get(p, "ppo", kind=dict))
        group = PPO_GROUPS[spec.agent]
        if group:
            values.update(params.get(p, group, default={}, kind=dict))
        config = _build(PPOConfig, values, group or "ppo")
    return replace(config, **budget)


def world_inputs(p: dict, world: str, root: Path = Path(".")) -> dict:
    """The world a run plays in and the goal model it samples from (``goals.model``)."""
    w = get_world(world, "train.world")
    name = goal_model_name(w, params.get(p, "goals.model", default="world", kind=str))
    return {"world": w.name, "goal_model": root / "data/goals" / f"{name}.json"}


def inputs_for(p: dict, spec: registry.PairSpec, root: Path = Path("."),
               transfer: bool = False, world: str | None = None) -> RunInputs:
    """Artifact paths of a pair (reward model, warm start, discriminator, reward monitor) and
    its world (``world``, default ``train.world``)."""
    reward = None
    if spec.reward_model:
        reward = root / "models/reward" / REWARD_MODELS[spec.reward_model] / "model.pt"
        if not reward.exists():
            raise DpwaError(f"{reward}: reward model not built "
                            f"(run `dvc repro reward@{REWARD_MODELS[spec.reward_model]}`)")
    monitor_name = params.get(p, "train.monitor_reward", default=None)
    monitor = root / "models/reward" / monitor_name / "model.pt" if monitor_name else None
    if monitor is not None and not monitor.exists():
        raise DpwaError(f"{monitor}: train.monitor_reward model not built "
                        f"(run `dvc repro reward@{monitor_name}`)")
    return RunInputs(
        db_dir=root / "data/raw/multiwoz/db",
        vocab=root / "data/vocab/actions.json",
        **world_inputs(p, world or params.get(p, "train.world", default="paper", kind=str),
                       root),
        train_table=root / "data/vocab/train.parquet",
        reward_model=reward,
        monitor_model=monitor,
        init_policy=root / "models/pretrain/policy.pt" if spec.needs_init_policy else None,
        discriminator=(root / f"models/pretrain/{spec.ppo_reward}.pt"
                       if spec.uses_discriminator_init else None),
        success_criterion=params.get(p, "train.success_criterion", kind=str),
        goal_domains=tuple(params.get(p, "transfer.domains", kind=list)) if transfer else (),
    )


def jobs_for(p: dict, pair: str, seeds: list[int], out_root: Path = Path("models/policy"),
             resume: bool = True) -> list[SeedJob]:
    """One job per seed of ``pair``."""
    spec, transfer = parse_pair(pair)
    config, inputs = config_for(p, spec), inputs_for(p, spec, transfer=transfer)
    return [SeedJob(pair, seed, config, out_root / pair / f"seed{seed}", inputs, resume)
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
            raise DpwaError(f"--seeds {override!r}: expected distinct non-negative integers, "
                            "comma-separated (e.g. 0,1,2)")
    if isinstance(raw, int) and not isinstance(raw, bool):
        raw = list(range(raw))
    if not isinstance(raw, list) or not raw or not all(isinstance(s, int) for s in raw):
        raise DpwaError(f"params.yaml: train.seeds must be a count or a list of integers, got {raw!r}")
    return raw


def run(p: dict, pair: str, seeds: list[int] | None = None, workers: int | None = None,
        progress: bool = True) -> dict:
    """Train all seeds of ``pair``; returns {seed: summary} and writes metrics/train/<pair>.json."""
    seeds = seeds or seeds_from(p)
    jobs = jobs_for(p, pair, seeds)
    results = run_jobs(train_seed, jobs, executor=params.get(p, "train.executor", kind=str),
                       workers=workers or params.get(p, "train.workers", kind=int),
                       log_dir=Path("models/policy") / pair / "submitit",
                       progress=progress, label=f"train {pair}")
    summary = {str(job.seed): result for job, result in zip(jobs, results, strict=True)}
    metrics.write(Path("metrics/train") / f"{pair}.json", {"pair": pair, "seeds": summary})
    return summary


@exit_on_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pair", required=True, help="e.g. dqn-gan-vae")
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument("--seeds", default=None, help="comma-separated (default: train.seeds)")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    p = params.load(args.params)
    summary = run(p, args.pair, seeds_from(p, args.seeds) if args.seeds else None, args.workers)
    for seed, result in summary.items():
        best = result.get("best") or {}
        print(f"{args.pair} seed {seed}: best success {best.get('success')} at "
              f"{best.get('frames')} frames")


if __name__ == "__main__":
    main()
