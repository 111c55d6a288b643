"""The `dpwa` command line: the same functions the DVC stages run, plus inspection tools."""

from __future__ import annotations

import functools
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from dpwa_cli import params as params_io
from dpwa_cli.errors import DpwaError

app = typer.Typer(help="Guided dialogue policy learning without adversarial learning in the loop.",
                  no_args_is_help=True, add_completion=False)
inspect_app = typer.Typer(help="Look inside pipeline artifacts.", no_args_is_help=True)
app.add_typer(inspect_app, name="inspect")
reward_app = typer.Typer(help="Learned reward models.", no_args_is_help=True)
app.add_typer(reward_app, name="reward")
console = Console()
err_console = Console(stderr=True)

ParamsOpt = typer.Option(Path("params.yaml"), "--params", help="Parameter file.")


def one_line_errors(fn):
    """Turn DpwaError into `error: <message>` and exit status 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except DpwaError as exc:
            err_console.print(f"[red]error:[/red] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(1) from None

    return wrapper


@app.command()
@one_line_errors
def fetch(params: Path = ParamsOpt, dest: Path = typer.Option(Path("data/raw/multiwoz"))) -> None:
    """Fetch the MultiWOZ split files and DBs (mirror copy or pinned download, SHA-256 checked)."""
    from dpwa_cli.data.fetch import fetch as fetch_files
    from stages.fetch import config_from_params

    config = config_from_params(params)
    hashes = fetch_files(dest, config)
    console.print(f"fetched {len(hashes)} files into {dest} (source: {config.source})")


@app.command()
@one_line_errors
def preprocess(params: Path = ParamsOpt) -> None:
    """Replay every split through the DST into data/processed/{train,val,test}.parquet."""
    from stages import preprocess as stage

    result = stage.run(params_io.load(params), Path("data/raw/multiwoz"), Path("data/processed"),
                       Path("metrics/preprocess.json"))
    _print_split_metrics(result)


@app.command()
@one_line_errors
def vocab(params: Path = ParamsOpt) -> None:
    """Build the action vocabulary and the action-labelled tables in data/vocab/."""
    from stages import vocab as stage

    result = stage.run(params_io.load(params), Path("data/processed"), Path("data/raw/multiwoz"),
                       Path("data/vocab"), Path("metrics/preprocess.json"), Path("metrics/data.json"))
    _print_split_metrics(result)


def _print_split_metrics(result: dict) -> None:
    table = Table("split", *[k for k in result["train"]])
    for split in ("train", "val", "test"):
        table.add_row(split, *[_fmt(v) for v in result[split].values()])
    console.print(table)


def _fmt(value) -> str:
    return f"{value:.4f}" if isinstance(value, float) else str(value)


DbOpt = typer.Option(Path("data/raw/multiwoz/db"), "--db", help="Directory of <domain>_db.json.")
VocabOpt = typer.Option(Path("data/vocab/actions.json"), "--vocab", help="Action vocabulary.")
GoalsOpt = typer.Option(Path("data/goals/goal_model.json"), "--goal-model", help="Goal model.")
GoalSplitOpt = typer.Option(None, "--goal-split",
                            help="Play the verbatim goals of this ConvLab split file instead.")


def _resources(db: Path, vocab: Path, goal_model: Path, goal_split: Path | None):
    from dpwa_cli.sim.env import SimResources

    return SimResources.load(db, vocab, goal_model, goal_split)


@app.command()
@one_line_errors
def simulate(
    policy: str = typer.Option("rule", help="rule | random"),
    dialogues: int = typer.Option(1000, min=1),
    seed: int = typer.Option(0),
    as_json: bool = typer.Option(False, "--json", help="Print the metrics as JSON."),
    db: Path = DbOpt, vocab: Path = VocabOpt, goal_model: Path = GoalsOpt,
    goal_split: Path = GoalSplitOpt,
) -> None:
    """Simulate dialogues of the rule or random system policy against the agenda user."""
    import json

    from rich.progress import track

    from dpwa_cli.sim.session import (
        aggregate,
        derive_seed,
        episode_seeds,
        random_policy,
        run_episode,
    )
    from dpwa_cli.sim.session import rule_policy as make_rule

    if policy not in ("rule", "random"):
        raise DpwaError(f"--policy: expected 'rule' or 'random', got {policy!r}")
    res = _resources(db, vocab, goal_model, goal_split)
    session = res.session()
    rule = make_rule(res.db) if policy == "rule" else None
    episodes = []
    for s in track(episode_seeds(seed, dialogues), description=f"simulate {policy}",
                   transient=True, disable=as_json, console=err_console):
        act = rule or random_policy(derive_seed(s, "policy"), len(res.vocab))
        episodes.append(run_episode(session, s, act))
    result = {"policy": policy, "dialogues": dialogues, "seed": seed, **aggregate(episodes)}
    if as_json:
        print(json.dumps(result, indent=2, sort_keys=True))
        return
    table = Table("metric", "value", title=f"{policy} policy, {dialogues} dialogues, seed {seed}")
    for key, value in result.items():
        if key not in ("policy", "dialogues", "seed"):
            table.add_row(key, _fmt(value))
    console.print(table)


@app.command()
@one_line_errors
def synth(
    dialogues: int = typer.Option(100, min=1),
    seed: int = typer.Option(0),
    out: Path = typer.Option(Path("data/synth/synth.json.zip"), help="ConvLab split file to write."),
    policy: str = typer.Option("rule", help="rule | random"),
    db: Path = DbOpt, vocab: Path = VocabOpt, goal_model: Path = GoalsOpt,
    goal_split: Path = GoalSplitOpt,
) -> None:
    """Write simulated dialogues in the ConvLab format (usable as a split by fetch/preprocess)."""
    from dpwa_cli.sim import synth as synth_lib

    res = _resources(db, vocab, goal_model, goal_split)
    result = synth_lib.synthesise(dialogues, seed, res.db, res.vocab, res.goals, policy,
                                  normalizer=res.normalizer)
    synth_lib.save(result, out)
    console.print(f"wrote {len(result)} {policy}-policy dialogues to {out}")


@app.command()
@one_line_errors
def chat(
    policy: str = typer.Option("rule", help="rule | random (when no --agent is given)"),
    agent: str = typer.Option(None, help="A trained agent, e.g. dqn (with --reward)."),
    reward: str = typer.Option(None, help="Its reward, e.g. gan-vae."),
    seed: int = typer.Option(0, help="Training seed of the agent (or the dialogue's, for rule/random)."),
    goal_seed: int = typer.Option(None, help="Episode (goal) seed of the dialogue (default: --seed)."),
    db: Path = DbOpt, vocab: Path = VocabOpt, goal_model: Path = GoalsOpt,
    goal_split: Path = GoalSplitOpt,
) -> None:
    """Show one simulated dialogue act by act, with its goal and final metrics."""
    import json

    from dpwa_cli.agents.system_agent import converse, load, load_rule

    res = _resources(db, vocab, goal_model, goal_split)
    episode = seed if goal_seed is None else goal_seed
    if agent or reward:
        if not (agent and reward):
            raise DpwaError("--agent and --reward go together")
        run_dir = Path("models/policy") / _pair(agent, reward) / f"seed{seed}"
        if not run_dir.exists():
            raise DpwaError(f"{run_dir}: not trained (run `dvc repro train@{_pair(agent, reward)}`)")
        system = load(run_dir, db_dir=db, vocab_path=vocab, normalizer=res.normalizer)
    elif policy == "rule":
        system = load_rule(db, normalizer=res.normalizer)
    elif policy == "random":
        system = None
    else:
        raise DpwaError(f"--policy: expected 'rule' or 'random', got {policy!r}")
    if system is None:
        from dpwa_cli.sim.session import SessionConfig, derive_seed, random_policy, run_episode

        session = res.session(SessionConfig(record=True))
        metrics = run_episode(session, episode, random_policy(derive_seed(episode, "policy"),
                                                             len(res.vocab))).as_dict()
        log, goal = session.log, session.goal
    else:
        log, metrics = converse(system, res, None, episode)
        goal = res.session().goal_for(episode)
    from dpwa_cli.sim.session import format_dialogue

    console.print(f"[bold]goal[/bold] {json.dumps(goal.to_json(), sort_keys=True)}", highlight=False)
    for line in format_dialogue(log):
        console.print(line, highlight=False)
    console.print(metrics)


def _pair(agent: str, reward: str) -> str:
    from dpwa_cli.agents.registry import validate_pair

    return validate_pair(agent, reward).name


@app.command()
@one_line_errors
def train(
    agent: str = typer.Option(..., help="dqn | wdqn | wdqn-keep | ppo | gail | airl | supervised"),
    reward: str = typer.Option(..., help="human | gan-ae | gan-vae | ... (see the error for pairs)"),
    seeds: str = typer.Option(None, help="Comma-separated seeds (default: train.seeds)."),
    frames: int = typer.Option(None, help="Frames per seed (default: train.frames)."),
    workers: int = typer.Option(None, help="Parallel seeds (default: train.workers)."),
    params: Path = ParamsOpt,
) -> None:
    """Train every seed of one agent × reward pair (resumes interrupted seeds)."""
    from stages import train as stage

    pair = _pair(agent, reward)
    p = params_io.load(params)
    if frames is not None:
        params_io.set_dotted(p, "train.frames", frames)
    summary = stage.run(p, pair, stage.seeds_from(p, seeds) if seeds else None, workers)
    table = Table("seed", "best success", "at frames", "last success", title=f"trained {pair}")
    for seed, result in summary.items():
        best, last = result.get("best") or {}, result.get("last") or {}
        table.add_row(seed, _fmt(best.get("success")), str(best.get("frames")),
                      _fmt(last.get("success")))
    console.print(table)


@app.command()
@one_line_errors
def evaluate(
    agent: str = typer.Option(..., help="dqn | wdqn | wdqn-keep | ppo | gail | airl | supervised"),
    reward: str = typer.Option(..., help="human | gan-ae | gan-vae | ..."),
    seeds: str = typer.Option(None, help="Comma-separated seeds (default: train.seeds)."),
    params: Path = ParamsOpt,
) -> None:
    """Evaluate each seed's best policy on fresh dialogues; print the seeds and mean ± std."""
    from dpwa_cli import metrics as metrics_io
    from stages import evaluate as stage
    from stages.train import seeds_from

    pair = _pair(agent, reward)
    p = params_io.load(params)
    result = stage.evaluate_pair(p, pair, seeds_from(p, seeds) if seeds else None)
    metrics_io.write(Path("metrics/eval") / f"{pair}.json", result)
    keys = ("success", "complete", "inform_f1", "book_rate", "turns", "system_actions")
    table = Table("seed", *keys, title=f"{pair}: best checkpoints on {result['dialogues']} "
                  "fresh dialogues (turns = user + system)")
    for seed, values in result["per_seed"].items():
        table.add_row(seed, *[_fmt(values.get(k)) for k in keys])
    table.add_row("mean ± std", *[_pm(result["mean"].get(k), result["std"].get(k)) for k in keys],
                  style="bold")
    console.print(table)


@app.command()
@one_line_errors
def report(params: Path = ParamsOpt,
           metrics_dir: Path = typer.Option(Path("metrics"), "--metrics-dir")) -> None:
    """Print the main results table (DQN family and baselines, next to the paper's numbers)."""
    from stages.report import main_table

    console.print(main_table(metrics_dir=metrics_dir, params_path=params))


def _pm(mean, std) -> str:
    return "—" if mean is None else f"{mean:.3f} ± {std:.3f}"


@inspect_app.command("state")
@one_line_errors
def inspect_state(
    dialogue_id: str,
    turn: int = typer.Argument(..., help="Index of the system turn in the dialogue log."),
    tables_dir: Path = typer.Option(Path("data/processed"), "--tables"),
) -> None:
    """Print the named active bits of one state of the preprocessed tables."""
    import pyarrow.compute as pc

    from dpwa_cli.data import tables
    from dpwa_cli.multiwoz.state import describe

    for split in ("train", "val", "test"):
        table = tables.read(tables_dir / f"{split}.parquet")
        mask = pc.and_(pc.equal(table.column("dialogue_id"), dialogue_id),
                       pc.equal(table.column("turn"), turn))
        rows = table.filter(mask)
        if rows.num_rows:
            break
    else:
        raise DpwaError(f"{tables_dir}: no row with dialogue_id {dialogue_id!r} and turn {turn}")
    bits = tables.states(rows)[0]
    out = Table("bit", "block", "name", title=f"{dialogue_id} turn {turn} ({split})")
    for index, block, name in describe(bits):
        out.add_row(str(index), block, name)
    console.print(out)
    console.print(f"user act: {rows.column('user_act')[0].as_py()}")
    console.print(f"system act: {rows.column('system_act')[0].as_py()}")


if __name__ == "__main__":
    app()
