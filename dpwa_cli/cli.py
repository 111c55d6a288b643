"""The `dpwa` command line: the same functions the DVC stages run, plus inspection tools.

Commands that produce a pipeline output go through DVC (``dpwa evaluate`` runs ``dvc repro
evaluate@<pair>``, cached when up to date, and prints the result; ``dpwa train`` without
overrides runs ``dvc repro train@<pair>``); ad-hoc runs (``dpwa train --seeds 7 --frames ...``)
write under ``runs/adhoc/`` and never touch a DVC output. Names (agents, rewards, worlds,
policies) are enums, so ``--help`` lists them and shells complete them. Each command imports the
libraries it uses when it runs, so ``dpwa --help`` and the light commands start without torch.
"""

from __future__ import annotations

import functools
import json
import threading
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.measure import Measurement
from rich.table import Table

from dpwa_cli.errors import DpwaError, shown

try:  # the layout reads pairs.yaml, whose rows make the choices below: a bad table is one line
    from dpwa_cli.layout import (
        PAIR_ROWS,
        REWARD_MODEL_FILE,
        REWARD_MODELS,
        Layout,
        rel,
        table_file,
    )
except DpwaError as exc:
    raise SystemExit(f"error: {' '.join(str(exc).split())}") from None

from dpwa_cli import params as params_io  # noqa: E402  (after the pairs table is known good)

app = typer.Typer(help="Guided dialogue policy learning without adversarial learning in the loop.",
                  no_args_is_help=True, add_completion=True)
inspect_app = typer.Typer(help="Look inside pipeline artifacts.", no_args_is_help=True)
app.add_typer(inspect_app, name="inspect")
reward_app = typer.Typer(help="Learned reward models.", no_args_is_help=True)
app.add_typer(reward_app, name="reward")
console = Console()
err_console = Console(stderr=True)

#: paths of the project in the working directory (option defaults)
LAYOUT = Layout(Path("."))
ADHOC_ROOT = LAYOUT.adhoc_dir
EVAL_KEYS = ("success", "complete", "inform_f1", "book_rate", "turns", "system_actions")


# --- names (the pairs' from pairs.yaml; the others kept equal to theirs by tests/test_cli.py) --

def _choices(name: str, doc: str, values) -> type[Enum]:
    """A str Enum of ``values`` (member names: the values with ``_`` for ``-``) for typer."""
    choices = Enum(name, {v.replace("-", "_"): v for v in dict.fromkeys(values)}, type=str)
    choices.__doc__ = doc
    return choices


#: the agents and rewards of pairs.yaml's rows (layout.PAIR_ROWS)
Agent = _choices("Agent", "Agents of the agent x reward pairs (pairs.yaml).",
                 (row.agent for row in PAIR_ROWS.values()))
Reward = _choices("Reward", "Rewards of the pairs: r_Human, a learned reward model, or a "
                  "baseline's own (pairs.yaml).", (row.reward for row in PAIR_ROWS.values()))


class RewardModelName(str, Enum):
    """A reward model: a learned reward's name or its reward@<name> stage."""

    gan_vae = "gan-vae"
    gan_ae = "gan-ae"
    gan_vae_nohotel = "gan-vae-nohotel"
    gan_vae_full_factored = "gan-vae-full-factored"
    gan_vae_full = "gan-vae-full"
    gan_ae_full = "gan-ae-full"
    gan_ae_nohotel = "gan-ae-nohotel"
    gan_vae_fullfactored = "gan-vae-fullfactored"
    gan_vae_nohotel_nodomain = "gan-vae-nohotel-nodomain"


class WorldName(str, Enum):
    """Simulated worlds (dpwa_cli.sim.world)."""

    paper = "paper"
    convlab2 = "convlab2"


class PolicyName(str, Enum):
    """Built-in system policies."""

    rule = "rule"
    random = "random"


class Split(str, Enum):
    train = "train"
    val = "val"
    test = "test"


# --- shared options ---------------------------------------------------------------------------

ParamsOpt = Annotated[Path, typer.Option("--params", help="Parameter file.")]
DbOpt = Annotated[Path, typer.Option("--db", help="Directory of <domain>_db.json.")]
VocabOpt = Annotated[Path, typer.Option("--vocab", help="Action vocabulary.")]
GoalsOpt = Annotated[Path | None, typer.Option(
    "--goal-model", help="Goal model (default: the goals stage's model of the world).")]
GoalSplitOpt = Annotated[Path | None, typer.Option(
    "--goal-split", help="Play the verbatim goals of this ConvLab split file instead.")]
WorldOpt = Annotated[WorldName | None, typer.Option(
    "--world", help="Simulated world (default: dpwa's own rules).")]
AgentOpt = Annotated[Agent, typer.Option("--agent", help="Agent of the pair.")]
RewardOpt = Annotated[Reward, typer.Option("--reward", help="Reward of the pair.")]
SeedsOpt = Annotated[str | None, typer.Option(
    "--seeds", help="Comma-separated seeds (default: train.seeds).")]
DB_DIR = LAYOUT.db_dir
VOCAB = LAYOUT.vocab


def one_line_errors(fn):
    """Check the params file first (the command's ``--params``, else the project's params.yaml
    when there is one), so no command works from a bad file; turn DpwaError into
    `error: <message>` and exit status 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            _check_params(kwargs.get("params"))
            return fn(*args, **kwargs)
        except DpwaError as exc:
            message = " ".join(str(exc).split())
            err_console.print(f"[red]error:[/red] {message}", highlight=False, soft_wrap=True)
            raise typer.Exit(1) from None
        except OSError as exc:  # a filesystem fault no code named: still one line
            from dpwa_cli.atomic import os_error

            message = " ".join(str(os_error(exc, doing=None)).split())
            err_console.print(f"[red]error:[/red] {message}", highlight=False, soft_wrap=True)
            raise typer.Exit(1) from None

    return wrapper


def _check_params(path: Path | None) -> None:
    """DpwaError naming the key unless the params file passes the schema: ``path`` (a command's
    ``--params``), else the project's params.yaml (the working directory's project), if any."""
    if path is None or (path == Path("params.yaml") and not path.is_file()):
        from dpwa_cli.layout import find_project

        root = find_project(Path.cwd()) or Path.cwd()
        if (root / "params.yaml").is_file():
            params_io.load(root / "params.yaml", where=rel(root / "params.yaml", Path.cwd()))
        return
    params_io.load(path)


def _value(name: Enum | str | None) -> str | None:
    return name.value if isinstance(name, Enum) else name


def _print_wide(table: Table) -> None:
    """Print ``table`` at its natural width (never squeezing headers into a narrow terminal)."""
    width = Measurement.get(console, console.options.update_width(10_000), table).maximum
    out = console if width <= console.width else Console(width=width)
    out.print(table)


def _fmt(value) -> str:
    return f"{value:.4f}" if isinstance(value, float) else str(value)


def _pm(mean, std) -> str:
    return "—" if mean is None else f"{mean:.3f} ± {std or 0.0:.3f}"


# --- data stages ------------------------------------------------------------------------------

@app.command()
@one_line_errors
def fetch(params: ParamsOpt = Path("params.yaml"),
          dest: Annotated[Path, typer.Option(help="Where to put the files.")] = LAYOUT.raw_dir
          ) -> None:
    """Fetch the MultiWOZ split files and DBs (mirror copy or pinned download, SHA-256 checked)."""
    from dpwa_cli.data.fetch import fetch as fetch_files
    from dpwa_cli.pipeline.fetch import config_from_params

    config = config_from_params(params)
    hashes = fetch_files(dest, config)
    console.print(f"fetched {len(hashes)} files into {dest} (source: {config.source})")


@app.command()
@one_line_errors
def preprocess(params: ParamsOpt = Path("params.yaml")) -> None:
    """Replay every split through the DST into the state tables (the preprocess stage)."""
    from dpwa_cli.pipeline import preprocess as stage

    result = stage.run(params_io.load(params), LAYOUT.raw_dir, LAYOUT.processed_dir,
                       LAYOUT.preprocess_metrics)
    _print_split_metrics(result)


@app.command()
@one_line_errors
def vocab(params: ParamsOpt = Path("params.yaml")) -> None:
    """Build the action vocabulary and the action-labelled tables (the vocab stage)."""
    from dpwa_cli.pipeline import vocab as stage

    result = stage.run(params_io.load(params), LAYOUT.processed_dir, LAYOUT.raw_dir,
                       LAYOUT.vocab_dir, LAYOUT.preprocess_metrics, LAYOUT.data_metrics)
    _print_split_metrics(result)


def _print_split_metrics(result: dict) -> None:
    table = Table("split", *[k for k in result["train"]])
    for split in ("train", "val", "test"):
        table.add_row(split, *[_fmt(v) for v in result[split].values()])
    _print_wide(table)


# --- simulation -------------------------------------------------------------------------------

#: the longest --turn-timeout: the most seconds a thread's wait takes
TURN_TIMEOUT_MAX = threading.TIMEOUT_MAX

def _resources(db: Path, vocab: Path, goal_model: Path | None, goal_split: Path | None,
               world: str | None = None):
    from dpwa_cli.sim.env import SimResources
    from dpwa_cli.sim.world import get_world, goal_model_name

    w = get_world(world, "--world") if world is not None else None
    if goal_model is None and goal_split is None:
        goal_model = LAYOUT.goal_model(goal_model_name(w))
    return SimResources.load(db, vocab, goal_model, goal_split, world=w)


@app.command()
@one_line_errors
def simulate(
    policy: Annotated[PolicyName, typer.Option(help="Built-in system policy.")] = PolicyName.rule,
    agent: Annotated[str | None, typer.Option(
        "--agent", metavar="MODULE:FACTORY",
        help="An external act-level system instead of --policy: FACTORY() returns an object with "
             "reset() and respond(user_act) -> system_act (a result that is not a system act "
             "counts as malformed; one that raises stops the run).")] = None,
    agent_path: Annotated[list[Path] | None, typer.Option(
        metavar="DIR", help="Directory put first on sys.path to import --agent's module "
                            "(repeatable: all are added, the first given first).")] = None,
    turn_timeout: Annotated[float, typer.Option(
        min=0, max=TURN_TIMEOUT_MAX, help="Seconds an --agent has for each reset()/respond() call before the run "
                    "stops with an error naming the dialogue and turn (0: no limit).")] = 5.0,
    world: WorldOpt = None,
    dialogues: Annotated[int, typer.Option(min=1)] = 1000,
    seed: int = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as JSON.")] = False,
    db: DbOpt = DB_DIR, vocab: VocabOpt = VOCAB, goal_model: GoalsOpt = None,
    goal_split: GoalSplitOpt = None,
) -> None:
    """Simulate dialogues of a system (rule, random, or any act-level agent) against the agenda
    user; print the mean metrics. Any number of dialogues runs in constant memory (each
    dialogue's metrics are summed as it ends); Ctrl-C prints the means so far in one line and
    exits 130."""
    from rich.progress import Progress

    from dpwa_cli.sim.session import (
        RunningMetrics,
        derive_seed,
        iter_episode_seeds,
        random_policy,
        run_episode,
    )
    from dpwa_cli.sim.session import rule_policy as make_rule

    world_name = _value(world)
    res = _resources(db, vocab, goal_model, goal_split, world_name)
    session = res.session()
    seeds = iter_episode_seeds(seed, dialogues)
    if agent is not None:
        from dpwa_cli.sim.external import make_agent, play_each

        label = agent
        episodes = (m for _, m in play_each(make_agent(agent, agent_path), session, seeds,
                                            turn_timeout=turn_timeout or None,
                                            name=f"agent {agent}"))
    else:
        label = _value(policy)
        rule = make_rule(res.db) if label == "rule" else None
        episodes = (run_episode(session, s, rule or random_policy(derive_seed(s, "policy"),
                                                                   len(res.vocab)))
                    for s in seeds)
    running = RunningMetrics()
    try:
        with Progress(console=err_console, transient=True, disable=as_json) as progress:
            task = progress.add_task(f"simulate {label}", total=dialogues)
            for m in episodes:
                running.add(m)
                progress.advance(task)
    except KeyboardInterrupt:
        done = running.result() if running.n else None
        means = "" if done is None else (
            f": success {done['success']:.4f}, complete {done['complete']:.4f}, turns "
            f"{done['turns']:.2f}")
        err_console.print(f"interrupted after {running.n:,} of {dialogues:,} dialogues{means}",
                          highlight=False, soft_wrap=True)
        raise typer.Exit(130) from None
    metrics = running.result()
    result = {"policy": label, "world": world_name, "dialogues": dialogues, "seed": seed,
              **metrics}
    if as_json:
        print(json.dumps(result, indent=2, sort_keys=True))
        return
    title = f"{label}, {dialogues} dialogues, seed {seed}, world {world_name or 'dpwa'}"
    table = Table("metric", "value", title=title)
    for key, value in result.items():
        if key not in ("policy", "world", "dialogues", "seed"):
            table.add_row(key, _fmt(value))
    console.print(table)


@app.command()
@one_line_errors
def synth(
    dialogues: Annotated[int, typer.Option(min=1)] = 100,
    seed: int = 0,
    out: Annotated[Path, typer.Option(help="ConvLab split file to write.")] = Path(
        "data/synth/synth.json.zip"),
    policy: Annotated[PolicyName, typer.Option(help="System policy.")] = PolicyName.rule,
    world: WorldOpt = None,
    db: DbOpt = DB_DIR, vocab: VocabOpt = VOCAB, goal_model: GoalsOpt = None,
    goal_split: GoalSplitOpt = None,
) -> None:
    """Write simulated dialogues in the ConvLab format (usable as a split by fetch/preprocess)."""
    from dpwa_cli.sim import synth as synth_lib

    res = _resources(db, vocab, goal_model, goal_split, _value(world))
    result = synth_lib.synthesise(dialogues, seed, res.db, res.vocab, res.goals, _value(policy),
                                  normalizer=res.normalizer)
    synth_lib.save(result, out)
    console.print(f"wrote {len(result)} {_value(policy)}-policy dialogues to {out}")


@app.command()
@one_line_errors
def chat(
    policy: Annotated[PolicyName, typer.Option(
        help="Built-in policy (when no --agent is given).")] = PolicyName.rule,
    agent: Annotated[Agent | None, typer.Option(help="A trained agent (with --reward).")] = None,
    reward: Annotated[Reward | None, typer.Option(help="Its reward.")] = None,
    seed: Annotated[int, typer.Option(
        help="Training seed of the agent (or the dialogue's, for rule/random).")] = 0,
    goal_seed: Annotated[int | None, typer.Option(
        help="Episode (goal) seed of the dialogue (default: --seed).")] = None,
    world: WorldOpt = None,
    db: DbOpt = DB_DIR, vocab: VocabOpt = VOCAB, goal_model: GoalsOpt = None,
    goal_split: GoalSplitOpt = None,
) -> None:
    """Show one simulated dialogue act by act, with its goal and final metrics."""
    from dpwa_cli.agents.system_agent import converse, load, load_rule

    world_name = _value(world)
    res = _resources(db, vocab, goal_model, goal_split, world_name)
    episode = seed if goal_seed is None else goal_seed
    if agent or reward:
        if not (agent and reward):
            raise DpwaError("--agent and --reward go together")
        pair = _pair(agent, reward)
        run_dir = LAYOUT.seed_dir(pair, seed)
        if not run_dir.exists():
            raise DpwaError(f"{run_dir}: not trained (run `dvc repro train@{pair}`)")
        system = load(run_dir, world=world_name, db_dir=db, vocab_path=vocab,
                      normalizer=res.normalizer)
    elif _value(policy) == "rule":
        system = load_rule(db, world=world_name, normalizer=res.normalizer)
    else:
        system = None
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


# --- policies ---------------------------------------------------------------------------------

def _pair(agent: Agent | str, reward: Reward | str) -> str:
    from dpwa_cli.agents.registry import validate_pair

    return validate_pair(_value(agent), _value(reward)).name


def _project_root() -> Path:
    """The project root (the directory holding dvc.yaml), from the working directory."""
    from dpwa_cli.agents.system_agent import find_root

    return find_root(Path.cwd())


def dvc_repro(target: str, root: Path, single_item: bool = False) -> str:
    """``dvc repro <target>`` in ``root`` after the params stage (DVC skips what is up to date;
    ``single_item``: no other upstream stage); DpwaError with the failing stage's own error."""
    from dpwa_cli.pipeline.repro import repro

    return repro(target, root, single_item)


def _seed_list(p: dict, seeds: str) -> list[int]:
    from dpwa_cli.pipeline.train import seeds_from

    out = seeds_from(p, seeds)
    if any(s < 0 for s in out):  # seeds_from refuses them too; kept for older stage code
        raise DpwaError(f"--seeds {shown(seeds)}: expected non-negative integers")
    return out


@app.command()
@one_line_errors
def train(
    agent: AgentOpt,
    reward: RewardOpt,
    seeds: SeedsOpt = None,
    frames: Annotated[int | None, typer.Option(help="Frames per seed (default: train.frames, or ppo.frames for the PPO family).")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Parallel seeds of an ad-hoc run (pipeline runs use execution.workers).")] = None,
    out: Annotated[Path, typer.Option(help="Root of ad-hoc runs.")] = ADHOC_ROOT,
    params: ParamsOpt = Path("params.yaml"),
) -> None:
    """Train one agent × reward pair.

    Without --seeds/--frames/--workers: the pipeline's stage, `dvc repro train@<pair>` (with
    what it needs; skipped when up to date). With any of them: an ad-hoc run into --out/<pair>/seed<k> (resumed if
    interrupted); no DVC output (the pipeline's policies and train metrics) is touched.
    """
    pair = _pair(agent, reward)
    from dpwa_cli import params_schema

    if frames is not None:  # the same rule as train.frames in params.yaml
        params_schema.check("train.frames", frames, f"--frames {frames}")
    if workers is not None:
        params_schema.check("execution.workers", workers, f"--workers {workers}")
    if seeds is None and frames is None and workers is None:
        root = _project_root()
        dvc_repro(f"train@{pair}", root)
        layout = Layout(root)
        summary = _read_json(layout.train_metrics(pair))["seeds"]
        title = f"trained {pair} (pipeline: {rel(layout.pair_dir(pair), root)})"
    else:
        from dpwa_cli.pipeline import train as stage

        p = params_io.load(params)
        if frames is not None:  # this run's budget, whichever family
            params_io.set_dotted(p, "train.frames", frames)
            params_io.set_dotted(p, "ppo.frames", frames)
        seed_list = _seed_list(p, seeds) if seeds is not None else stage.seeds_from(p)
        summary = stage.train_pair(p, pair, LAYOUT, seeds=seed_list, workers=workers,
                                   pair_dir=out / pair, executor="local")
        title = f"trained {pair} (ad hoc: {out / pair})"
    table = Table("seed", "best success", "at frames", "last success", title=title)
    for seed, result in summary.items():
        best, last = result.get("best") or {}, result.get("last") or {}
        table.add_row(seed, _fmt(best.get("success")), str(best.get("frames")),
                      _fmt(last.get("success")))
    _print_wide(table)


def _read_json(path: Path) -> dict:
    from dpwa_cli import json_files

    data = json_files.read(path, "metrics file")
    if not isinstance(data, dict):
        raise DpwaError(f"{path}: expected a JSON object")
    return data


def eval_table(result: dict) -> Table:
    """Seeds and mean ± std of an evaluation result (an evaluate@ stage's file)."""
    table = Table("seed", *EVAL_KEYS, title=f"{result.get('pair')}: best checkpoints on "
                  f"{result.get('dialogues')} fresh dialogues (turns = user + system)")
    for seed, values in (result.get("per_seed") or {}).items():
        table.add_row(str(seed), *[_fmt(values.get(k)) for k in EVAL_KEYS])
    mean, std = result.get("mean") or {}, result.get("std") or {}
    table.add_row("mean ± std", *[_pm(mean.get(k), std.get(k)) for k in EVAL_KEYS],
                  style="bold")
    worlds = result.get("worlds") or {}
    if len(worlds) > 1:
        for world, values in worlds.items():
            m, s = values.get("mean") or {}, values.get("std") or {}
            table.add_row(f"world {world}", *[_pm(m.get(k), s.get(k)) for k in EVAL_KEYS])
    return table


@app.command()
@one_line_errors
def evaluate(
    agent: AgentOpt,
    reward: RewardOpt,
    seeds: Annotated[str | None, typer.Option(
        help="Ad hoc: evaluate only these seeds and print (writes nothing).")] = None,
    params: ParamsOpt = Path("params.yaml"),
    world: Annotated[WorldName | None, typer.Option(
        help="Show this world's evaluation (default: the home world, train.world, with a "
             "summary row per world).")] = None,
) -> None:
    """Each seed's best policy on fresh dialogues: runs `dvc repro --single-item evaluate@<pair>`
    (cached when up to date; never trains) and prints its result as seeds and
    mean ± std (in every world of evaluate.worlds; --world selects one)."""
    pair = _pair(agent, reward)
    if seeds is not None:
        from dpwa_cli.pipeline import evaluate as stage

        p = params_io.load(params)
        result = stage.evaluate_pair(p, pair, LAYOUT, _seed_list(p, seeds))
    else:
        root = _project_root()
        layout = Layout(root)
        if not layout.pair_dir(pair).exists():
            raise DpwaError(f"{rel(layout.pair_dir(pair), root)}: not trained (run `dpwa train "
                            f"--agent {_value(agent)} --reward {_value(reward)}`)")
        dvc_repro(f"evaluate@{pair}", root, single_item=True)  # a look-up: never trains
        result = _read_json(layout.eval_metrics(pair))
    if world is not None:
        result = select_world(result, _value(world))
    _print_wide(eval_table(result))


class BaselineName(str, Enum):
    """The evaluated baselines (layout.BASELINES)."""

    rule = "rule"
    random = "random"
    supervised_warmup = "supervised-warmup"


@app.command()
@one_line_errors
def failures(
    agent: Annotated[Agent | None, typer.Option(help="Agent of the pair (with --reward).")] = None,
    reward: Annotated[Reward | None, typer.Option(help="Reward of the pair.")] = None,
    baseline: Annotated[BaselineName | None, typer.Option(
        help="A baseline instead of a pair.")] = None,
    world: Annotated[WorldName | None, typer.Option(
        help="Only this world (default: every evaluation world).")] = None,
    show: Annotated[int | None, typer.Option(
        min=0, help="Show this failed dialogue (0 = the first) of --seed act by act.")] = None,
    seed: Annotated[int, typer.Option(help="The seed whose failed dialogue --show picks.")] = 0,
    params: ParamsOpt = Path("params.yaml"),
) -> None:
    """Why one pair's final-evaluation dialogues fail: its failure rate and primary-cause shares
    per world (the report's table, from metrics/dialogues/<pair>.parquet), or, with --show, one
    failed dialogue played again act by act with its causes."""
    from dpwa_cli.failures import table as dialogue_table
    from dpwa_cli.failures.causes import CAUSES
    from dpwa_cli.report import failures as failure_report

    if baseline is not None:
        if agent or reward:
            raise DpwaError("--baseline goes without --agent and --reward")
        name = _value(baseline)
    elif agent and reward:
        name = _pair(agent, reward)
    else:
        raise DpwaError("expected --agent and --reward (a pair), or --baseline")
    path = LAYOUT.dialogue_table(name)
    if not path.exists():
        stage = f"baseline@{name}" if baseline is not None else f"evaluate@{name}"
        raise DpwaError(f"{path}: no per-dialogue table (run `dvc repro {stage}`)")
    df = dialogue_table.read(path).to_pandas()
    worlds = list(dict.fromkeys(df["world"]))
    if world is not None:
        if _value(world) not in worlds:
            raise DpwaError(f"--world {_value(world)}: not in {path} (worlds: {', '.join(worlds)})")
        df = df[df["world"] == _value(world)]
    if show is None:
        _print_wide(failures_table(name, failure_report.cause_summary(df, CAUSES)))
        return
    chosen = _value(world) or worlds[0]
    failed = df[(df["world"] == chosen) & (df["seed"] == seed) & ~df["success"]]
    if show >= len(failed):
        raise DpwaError(f"--show {show}: seed {seed} has {len(failed)} failed dialogue"
                        f"{'s' * (len(failed) != 1)} in the {chosen} world")
    row = failed.sort_values("goal").iloc[show]
    from dpwa_cli.pipeline.evaluate import replay_dialogue
    from dpwa_cli.sim.session import format_dialogue

    log, played, goal = replay_dialogue(params_io.load(params), name, LAYOUT, chosen, seed,
                                        int(row["goal"]))
    recorded = (row["cause"], tuple(row["secondary"]))
    again = (played.diagnosis.primary, played.diagnosis.secondary)
    if again != recorded:
        raise DpwaError(f"{path}: goal {row['goal']} of seed {seed} replays with causes "
                        f"{again}, the table says {recorded} (a stale table: re-run its stage)")
    console.print(f"[bold]{name}[/bold] seed {seed}, {chosen} world, goal {row['goal']} "
                  f"({', '.join(row['domains'])})", highlight=False)
    console.print(f"[bold]goal[/bold] {json.dumps(goal, sort_keys=True)}", highlight=False)
    for line in format_dialogue(log):
        console.print(line, highlight=False)
    causes = ", ".join(played.diagnosis.secondary) or "none"
    console.print(f"[bold]failed[/bold]: primary cause {played.diagnosis.primary}; secondary: "
                  f"{causes} (docs/reference.md, \"Why dialogues fail\")", highlight=False)


def failures_table(name: str, summary: dict) -> Table:
    """One pair's failure rate and primary-cause shares per world (results.md's rows)."""
    from dpwa_cli.failures.causes import CAUSES

    used = [c for c in CAUSES if any(s["shares"].get(c) for s in summary.values())]
    table = Table("world", "dialogues", "failure rate", *used,
                  title=f"{name}: primary causes of failure (share of the failed dialogues)")
    for world, s in summary.items():
        table.add_row(world, str(s["dialogues"]), f"{s['failure_rate']:.3f}",
                      *(f"{s['shares'].get(c, 0.0):.3f}" if s["shares"] else "—" for c in used))
    return table


def select_world(result: dict, world: str) -> dict:
    """An evaluation result with one world's per-seed values and mean ± std at the top level."""
    worlds = result.get("worlds") or {}
    if world not in worlds:
        have = ", ".join(worlds) or "none (evaluated before per-world evaluation)"
        raise DpwaError(f"--world {world}: not in this evaluation (worlds: {have}; "
                        "see evaluate.worlds in params.yaml)")
    chosen = worlds[world]
    return {**result, "pair": f"{result.get('pair')} ({world} world)", "worlds": {},
            "per_seed": chosen.get("per_seed"), "mean": chosen.get("mean"),
            "std": chosen.get("std")}


@app.command()
@one_line_errors
def report(params: ParamsOpt = Path("params.yaml"),
           metrics_dir: Annotated[Path, typer.Option("--metrics-dir")] = LAYOUT.metrics_dir
           ) -> None:
    """Print the main results table (DQN family and baselines, next to the paper's numbers)."""
    from dpwa_cli.pipeline.report import main_table

    console.print(main_table(metrics_dir=metrics_dir, params_path=params))


# --- reward models ----------------------------------------------------------------------------

def reward_model_path(reward: RewardModelName | str, models_dir: Path) -> Path:
    """A learned reward's name (``gan-vae`` = ``gan-vae-full``) or a reward stage name -> the
    frozen model file of its reward stage under ``models_dir``."""
    name = _value(reward)
    valid = {m.value for m in RewardModelName}
    if name not in valid:
        raise DpwaError(f"--reward {shown(name)}: expected one of {', '.join(sorted(valid))}")
    stage_name = REWARD_MODELS.get(name, name)
    path = models_dir / stage_name / REWARD_MODEL_FILE
    if not path.exists():
        raise DpwaError(f"{path}: reward model not built (run `dvc repro reward@{stage_name}`)")
    return path


@reward_app.command("score")
@one_line_errors
def reward_score(
    reward: Annotated[RewardModelName, typer.Option(help="Reward model.")] = RewardModelName.gan_vae,
    split: Annotated[Split, typer.Option(help="Table to score.")] = Split.val,
    seed: Annotated[int, typer.Option(
        min=0, help="Seed of the swapped actions and generator (numpy's: non-negative).")] = 0,
    tables_dir: Annotated[Path, typer.Option(
        "--tables", help="Action-labelled tables.")] = LAYOUT.vocab_dir,
    models_dir: Annotated[Path, typer.Option(
        "--models", help="Reward model root.")] = LAYOUT.reward_root,
    as_json: Annotated[bool, typer.Option("--json", help="Print the scores as JSON.")] = False,
) -> None:
    """Mean D(s,a) on a split's human pairs, on action-swapped pairs and on generator samples."""
    from dpwa_cli.reward.data import load_pairs
    from dpwa_cli.reward.model import RewardModel, score_split

    model = RewardModel.load(reward_model_path(reward, models_dir))
    states, actions, _ = load_pairs(tables_dir / f"{_value(split)}.parquet")
    result = score_split(model, states, actions, seed)
    if as_json:
        print(json.dumps({"reward": _value(reward), "split": _value(split), **result},
                         indent=2, sort_keys=True))
        return
    table = Table("pairs", "value",
                  title=f"{_value(reward)} on {_value(split)} ({result['n']} human pairs)")
    for key in ("mean_d_human", "mean_log_d_human", "mean_d_swapped", "mean_d_generated",
                "auc_human_vs_swapped"):
        table.add_row(key, f"{result[key]:.4f}")
    console.print(table)


# --- inspection -------------------------------------------------------------------------------

MAX_TURN_INDEX = 2**31 - 1


@inspect_app.command("state")
@one_line_errors
def inspect_state(
    dialogue_id: Annotated[str, typer.Argument(help="Dialogue id, e.g. MUL0012.json.")],
    turn: Annotated[int, typer.Argument(help="Index of the system turn in the dialogue log.")],
    tables_dir: Annotated[Path, typer.Option("--tables")] = LAYOUT.processed_dir,
) -> None:
    """Print the named active bits of one state of the preprocessed tables."""
    import pyarrow.compute as pc

    from dpwa_cli.data import tables
    from dpwa_cli.multiwoz.state import describe

    if not 0 <= turn <= MAX_TURN_INDEX:
        raise DpwaError(f"turn {turn}: expected a turn index in [0, {MAX_TURN_INDEX}]")
    for split in ("train", "val", "test"):
        table = tables.read(tables_dir / table_file(split))
        mask = pc.and_(pc.equal(table.column("dialogue_id"), dialogue_id),
                       pc.equal(table.column("turn"), turn))
        rows = table.filter(mask)
        if rows.num_rows:
            break
    else:
        raise DpwaError(f"{tables_dir}: no row with dialogue_id {shown(dialogue_id)} and turn {turn}")
    bits = tables.states(rows)[0]
    out = Table("bit", "block", "name", title=f"{dialogue_id} turn {turn} ({split})")
    for index, block, name in describe(bits):
        out.add_row(str(index), block, name)
    console.print(out)
    console.print(f"user act: {rows.column('user_act')[0].as_py()}")
    console.print(f"system act: {rows.column('system_act')[0].as_py()}")


# Looking at runs (dpwa_cli/cli_runs.py): the pipeline's progress, experiments side by side.
from dpwa_cli import cli_runs  # noqa: E402

app.command("status")(one_line_errors(cli_runs.status))
app.command("compare")(one_line_errors(cli_runs.compare))

# Last, once every command is registered: docstrings reflowed, so help reads as written.
from dpwa_cli.help_text import reflow_app  # noqa: E402

reflow_app(app)

if __name__ == "__main__":
    app()
