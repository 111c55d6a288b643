"""The evaluate and baseline stages' logic: each seed's best policy on fresh simulated dialogues.

The result holds per-seed values and the mean ± std over seeds, in every evaluation world. The
baselines (``rule``, ``random`` and ``supervised-warmup``) are evaluated on the same goals. Every
dialogue is also recorded, with its verdict and failure causes, as a row of the pair's
per-dialogue table (:mod:`dpwa_cli.failures.table`); recording changes no number.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from dpwa_cli import params
from dpwa_cli.agents import registry
from dpwa_cli.agents.checkpoint import POLICY_FORMAT, RunFiles, load_checkpoint, load_policy
from dpwa_cli.agents.evaluation import run_episodes
from dpwa_cli.errors import DpwaError, shown
from dpwa_cli.failures import table as dialogue_table
from dpwa_cli.failures.record import DialogueRecorder, Played, play_recorded
from dpwa_cli.layout import BASELINES, Layout
from dpwa_cli.pipeline.executor import run_jobs
from dpwa_cli.pipeline.runs import (
    FINAL_EVAL_SEED_BASE,
    SeedJob,
    evaluate_seed,
    final_eval_seeds,
    make_env_fn,
    summarise,
)
from dpwa_cli.pipeline.train import env_inputs, execution, inputs_for, jobs_for, seeds_from
from dpwa_cli.sim.env import SimResources
from dpwa_cli.sim.session import (
    SessionConfig,
    aggregate,
    derive_seed,
    random_policy,
    rule_policy,
)
from dpwa_cli.sim.world import get_world


def context(p: dict) -> dict:
    """What every eval file records about how it was made."""
    return {"dialogues": params.get(p, "evaluate.dialogues", kind=int),
            "profile": params.get(p, "base.profile", default="paper"),
            "split_map": params.get(p, "data.split_map", kind=str)}


def eval_worlds(p: dict) -> list[str]:
    """The worlds every policy is scored in: ``train.world`` first, then ``evaluate.worlds``."""
    home = params.get(p, "train.world", default="paper", kind=str)
    get_world(home, "train.world")
    others = params.get(p, "evaluate.worlds", default=[home], kind=list)
    for i, w in enumerate(others):
        get_world(w, f"evaluate.worlds[{i}]")
    return [home] + [w for w in others if w != home]


def _with_worlds(head: dict, by_world: dict[str, dict]) -> dict:
    """``head`` with the home (first) world's numbers at the top level, what the tables compare
    with the paper, and every world's under ``worlds``."""
    home = next(iter(by_world))
    return {**head, "world": home, **by_world[home], "worlds": by_world}


def evaluate_pair(p: dict, pair: str, layout: Layout, seeds: list[int] | None = None,
                  workers: int | None = None, progress: bool = True) -> dict:
    """Mean ± std over seeds of the best checkpoints of ``pair``, in every evaluation world."""
    return evaluate_pair_dialogues(p, pair, layout, seeds, workers, progress)[0]


def evaluate_seed_recorded(job: SeedJob) -> tuple[dict, list[dict]]:
    """``runs.evaluate_seed``'s summary and the table rows of its dialogues in
    ``job.inputs.world`` (the recorder only watches: the same dialogues, the same numbers)."""
    recorders: list[DialogueRecorder] = []

    def record(env):
        recorders.append(DialogueRecorder(env))
        return recorders[-1]

    summary = evaluate_seed(job, wrap=record)
    return summary, dialogue_table.rows_of(recorders[0].played, job.seed,
                                           job.inputs.world or "dpwa", FINAL_EVAL_SEED_BASE)


def evaluate_pair_dialogues(p: dict, pair: str, layout: Layout, seeds: list[int] | None = None,
                            workers: int | None = None, progress: bool = True
                            ) -> tuple[dict, list[dict]]:
    """:func:`evaluate_pair`'s result and the rows of every dialogue it played."""
    spec = registry.pair_from_name(pair)
    ctx = context(p)
    eval_seeds = final_eval_seeds(ctx["dialogues"])
    base = jobs_for(p, pair, seeds or seeds_from(p), layout)
    by_world: dict[str, dict] = {}
    rows: list[dict] = []
    for world in eval_worlds(p):
        inputs = inputs_for(p, spec, layout, world=world)
        jobs = [replace(j, eval_seeds=eval_seeds, inputs=inputs) for j in base]
        results = run_jobs(evaluate_seed_recorded, jobs, executor="local",
                           workers=execution(p, workers)["workers"],
                           progress=progress, label=f"evaluate {pair} ({world})")
        per_seed = {str(j.seed): r for j, (r, _) in zip(jobs, results, strict=True)}
        rows += [row for _, seed_rows in results for row in seed_rows]
        mean, std = summarise(per_seed)
        by_world[world] = {"per_seed": per_seed, "mean": mean, "std": std}
    return _with_worlds({"pair": pair, "agent": spec.agent, "reward": spec.reward,
                         "frames": trained_frames([j.out_dir for j in base], pair),
                         "seeds": [j.seed for j in base], **ctx}, by_world), rows


def trained_frames(out_dirs: list[Path], pair: str) -> int:
    """The frame budget the seeds in ``out_dirs`` were trained for (their last checkpoints'),
    so a pair's summary states its own budget: the PPO family's may differ from ``train.frames``."""
    frames = {}
    for out_dir in out_dirs:
        last = RunFiles(out_dir).last
        if not last.exists():
            raise DpwaError(f"{last}: no trained policy (run `dvc repro train@{pair}`)")
        frames[out_dir] = load_checkpoint(last, POLICY_FORMAT).get("frames")
    budget = next(iter(frames.values()))
    if set(frames.values()) != {budget} or not isinstance(budget, int):
        listed = ", ".join(f"{d.name} {v}" for d, v in frames.items())
        raise DpwaError(f"{pair}: expected every seed trained for the same frames, got {listed}")
    return budget


def evaluate_baseline(p: dict, name: str, layout: Layout) -> dict:
    """The rule policy, the uniform random policy, or the supervised warm start (PPO's start)."""
    return evaluate_baseline_dialogues(p, name, layout)[0]


def evaluate_baseline_dialogues(p: dict, name: str, layout: Layout) -> tuple[dict, list[dict]]:
    """:func:`evaluate_baseline`'s result and the rows of every dialogue it played."""
    if name not in BASELINES:
        raise DpwaError(f"--baseline {shown(name)}: expected one of {', '.join(BASELINES)}")
    ctx = context(p)
    by_world, rows = {}, []
    for w in eval_worlds(p):
        by_world[w], world_rows = _baseline_in(p, name, w, final_eval_seeds(ctx["dialogues"]),
                                               layout)
        rows += world_rows
    return _with_worlds({"pair": name, "agent": name, "reward": None, "frames": 0,
                         "seeds": [0], **ctx}, by_world), rows


def _baseline_in(p: dict, name: str, world: str, eval_seeds: tuple[int, ...],
                 layout: Layout) -> tuple[dict, list[dict]]:
    inputs = env_inputs(p, layout, world)
    if name == "supervised-warmup":
        path = layout.warm_start
        if not path.exists():
            raise DpwaError(f"{path}: no warm-start policy (run `dvc repro pretrain`)")
        policy, payload = load_policy(path)
        env = DialogueRecorder(make_env_fn(inputs)(0))
        result = run_episodes(policy, env, eval_seeds)
        played = env.played
    elif name in ("rule", "random"):
        res = SimResources.load(inputs.db_dir, inputs.vocab, inputs.goal_model,
                                world=inputs.world)
        session = res.session()
        rule = rule_policy(res.db) if name == "rule" else None
        played = [play_recorded(session, s, rule or random_policy(derive_seed(s, "policy"),
                                                                    len(res.vocab)))
                  for s in eval_seeds]
        result = aggregate([e.metrics for e in played])
    else:
        raise DpwaError(f"--baseline {shown(name)}: expected one of {', '.join(BASELINES)}")
    keys = ("success", "complete", "inform_f1", "book_rate", "turns", "system_actions")
    values = {k: result.get(k) for k in keys}
    return ({"per_seed": {"0": values}, "mean": values, "std": dict.fromkeys(keys, 0.0)},
            dialogue_table.rows_of(played, 0, world, FINAL_EVAL_SEED_BASE))


def replay_dialogue(p: dict, name: str, layout: Layout, world: str, seed: int,
                    goal: int) -> tuple[list[dict], Played, dict]:
    """Final-evaluation dialogue ``goal`` of seed ``seed`` of ``name`` (a pair or a baseline) in
    ``world``, played again as the evaluate stage played it: its log (act by act, the input of
    ``format_dialogue``), its recorded verdict and causes, and its goal (ConvLab layout)."""
    episode = FINAL_EVAL_SEED_BASE + int(goal)
    if name in ("rule", "random"):
        inputs = env_inputs(p, layout, world)
        res = SimResources.load(inputs.db_dir, inputs.vocab, inputs.goal_model,
                                world=inputs.world)
        session = res.session(SessionConfig(record=True))
        policy = (rule_policy(res.db) if name == "rule"
                  else random_policy(derive_seed(episode, "policy"), len(res.vocab)))
        played = play_recorded(session, episode, policy)
        return session.log, played, session.goal.to_json()
    if name == "supervised-warmup":
        inputs, path = env_inputs(p, layout, world), layout.warm_start
    elif name in BASELINES:
        raise DpwaError(f"{name}: expected one of {', '.join(BASELINES)}")
    else:
        spec = registry.pair_from_name(name)
        job = jobs_for(p, name, [int(seed)], layout)[0]
        inputs, path = inputs_for(p, spec, layout, world=world), RunFiles(job.out_dir).best
    if not path.exists():
        raise DpwaError(f"{path}: no trained policy (run `dvc repro train@{name}`)")
    policy, _ = load_policy(path)
    env = DialogueRecorder(make_env_fn(inputs)(0))
    session = env.session
    session.config = replace(session.config, record=True)  # the log only; the same dialogue
    run_episodes(policy, env, [episode])
    return session.log, env.played[0], session.goal.to_json()
