"""Helpers shared by several test modules, so that no test module imports another: the empty
act, a project folder in the tiny world, and the lockstep comparisons with the real ConvLab
users (tests marked ``peer``)."""

from __future__ import annotations

import contextlib
import functools
import random
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import yaml

from dpwa_cli import params
from dpwa_cli.multiwoz.db import Database
from dpwa_cli.sim.external import load_factory

NONE = [["none", "none"]]
REPO = Path(__file__).resolve().parents[1]


@functools.cache
def committed(path: str) -> str:
    """The text of the repository file ``path`` as committed (git HEAD), never the working
    tree's copy, which the README's set-up run rewrites (params.yaml, reports/) and a user may
    edit; the working tree's file only outside a git checkout, or for a file not committed yet."""
    try:
        done = subprocess.run(["git", "show", f"HEAD:{path}"], cwd=REPO, capture_output=True,
                              text=True, timeout=60, check=False)
    except (OSError, subprocess.SubprocessError):
        done = None
    if done is not None and done.returncode == 0:
        return done.stdout
    return (REPO / path).read_text()


def repo_params(overrides: dict | None = None) -> dict:
    """The committed params.yaml (a fresh copy; see :func:`committed`), with dotted
    ``overrides`` set as ``dvc exp run -S`` sets them. Tests build their projects from it."""
    p = yaml.safe_load(committed("params.yaml"))
    for key, value in (overrides or {}).items():
        params.set_dotted(p, key, value)
    return p


# --- lockstep runs against the real ConvLab code (marker ``peer``) ------------------------------

@contextlib.contextmanager
def kept_random_state() -> Iterator[None]:
    """Restore the global ``random`` state afterwards (the ConvLab loops draw from it)."""
    state = random.getstate()
    try:
        yield
    finally:
        random.setstate(state)


def quiet_agent(spec: str, path: Path):
    """The agent a judge factory ``module:function`` under ``path`` builds, its prints on
    stderr."""
    with contextlib.redirect_stdout(sys.stderr):
        return load_factory(spec, path)()


def lockstep_seeds(n: int) -> list[int]:
    """The ``n`` dialogue seeds of the lockstep runs (drawn from ``random`` seeded 20200202)."""
    random.seed(20200202)
    return [random.randint(1, 100000) for _ in range(n)]


def lower_values(act: dict) -> dict:
    """``act`` with lower-cased string values, as the lockstep runs compare acts."""
    return {k: [[s, str(v).lower()] for s, v in p] for k, p in act.items()}


def convlab_goal_spec(goal) -> dict:
    """Our goal spec of a ConvLab user's goal object (its ``domains`` and ``domain_goals``)."""
    return {d: {"info": dict(goal.domain_goals[d].get("info", {})),
                "reqt": list(goal.domain_goals[d].get("reqt", {})),
                "book": dict(goal.domain_goals[d].get("book", {})),
                "fail_info": dict(goal.domain_goals[d].get("fail_info", {})),
                "fail_book": dict(goal.domain_goals[d].get("fail_book", {}))}
            for d in goal.domains}


def agenda_items(agenda) -> list[tuple[str, str, str]]:
    """A ConvLab user's agenda stack as our user's ``(diaact, slot, value)`` items."""
    return [(it["diaact"], it["slot"], str(it["value"]).lower())
            for it in agenda._Agenda__stack]


def opening_from(ours, stack: list[tuple[str, str, str]]) -> dict:
    """Make ``ours`` (an AgendaUser after reset) open as the ConvLab user did from ``stack``, its
    initial agenda, drawing from the global ``random``; return our opening act."""
    ours._stack = list(stack)
    ours._rng = random
    ours._turn, ours._push_num, ours.done, ours.cur_domain = 2, 0, False, None
    ours._next_incomplete()
    ours._finish_turn()
    return ours._pop()


def user_lockstep(agent, n: int, theirs, their_step, new_user,
                  max_turns: int | None = None) -> tuple[int, list]:
    """Play ``n`` dialogues of a ConvLab loop (``theirs``: its agenda user with its goal
    generator, ``agent`` live) and let our user (``new_user()``) answer every system act too,
    from the same goal, initial agenda and random stream; (dialogues compared, first
    differences). ``their_step(system_act or None)`` -> (their user act, over, the random state
    after their step), the global random state left as it was before it."""
    import numpy as np

    from dpwa_cli.multiwoz.goals import Goal

    diffs: list = []
    seeds = lockstep_seeds(n)
    for seed in seeds:
        random.seed(seed)
        np.random.seed(seed)
        theirs.init_session()
        g = theirs.goal
        ours = new_user()
        ours.reset(Goal(list(g.domains), convlab_goal_spec(g)), random.Random(0))
        stack = agenda_items(theirs.agenda)  # their initial agenda, then their opening turn
        usr, over, after = their_step(None)
        mine = opening_from(ours, stack)
        agent.reset()
        turn = 0
        while max_turns is None or turn < max_turns:
            if (random.getstate() != after or lower_values(mine) != lower_values(usr)
                    or ours.done != over):
                diffs.append((seed, turn, mine, usr))
                break
            if over:
                if ours.complete != bool(theirs.goal.task_complete()):
                    diffs.append((seed, "complete"))
                break
            system_act = agent.respond({k: [list(p) for p in v] for k, v in usr.items()})
            usr, over, after = their_step(system_act)
            mine = ours.respond(system_act)
            turn += 1
    return len(seeds), diffs


def play_in_world(agent, mirror_dir: Path, world: str, goal_model: str, n: int = 50) -> dict:
    """:func:`dpwa_cli.sim.external.play` of ``agent`` for ``n`` dialogues in ``world`` on the
    mirror's DB, goals from its ConvLab goal model file ``goal_model``."""
    from dpwa_cli.multiwoz.goal_models import read_convlab_goal_model
    from dpwa_cli.sim.external import play
    from dpwa_cli.sim.session import DialogueSession, SessionConfig, episode_seeds
    from dpwa_cli.sim.world import WORLDS

    db = Database.load(mirror_dir / "db")
    model = read_convlab_goal_model(mirror_dir / goal_model)
    session = DialogueSession(db, None, None, model, SessionConfig(world=WORLDS[world]))
    return play(agent, session, episode_seeds(20200202, n))


def write_project(root: Path, tables: dict[str, list[dict]], vocab) -> Path:
    """A project root as the pipeline leaves it: ``dvc.yaml``, ``data/raw/multiwoz/db`` (the
    seven DB files from ``tables``, taxi from the tiny world's) and ``data/vocab/actions.json``."""
    import json

    from dpwa_cli.multiwoz.ontology import DOMAINS
    from tests.fixtures.tiny_world import TAXI, write_db

    (root / "dvc.yaml").write_text("stages: {}\n")
    write_db(root / "data/raw/multiwoz/db",
             {d: TAXI if d == "taxi" else tables.get(d, []) for d in DOMAINS})
    (root / "data/vocab").mkdir(parents=True)
    (root / "data/vocab/actions.json").write_text(json.dumps(vocab.to_json()))
    return root


def dvc_project(root: Path, stages: dict, p: dict | None = None) -> Path:
    """A DVC project at ``root`` (``dvc init --no-scm``) whose dvc.yaml is the repository's own
    ``params`` stage followed by ``stages`` (stand-ins, each depending on the params stage's
    mark), and whose params.yaml is ``p`` (default: the committed params), beside the committed pairs.yaml. Its commands run with
    the repository importable (set ``PYTHONPATH`` to :data:`REPO` when running DVC)."""
    from dpwa_cli.layout import PARAMS_STAGE

    first = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"][PARAMS_STAGE]
    first["deps"] = ["params.yaml", "pairs.yaml"]  # the repository's code is not in the project
    root.mkdir(parents=True, exist_ok=True)
    (root / "dvc.yaml").write_text(yaml.safe_dump({"stages": {PARAMS_STAGE: first, **stages}},
                                                  sort_keys=False))
    (root / "params.yaml").write_text(yaml.safe_dump(repo_params() if p is None else p))
    (root / "pairs.yaml").write_text(committed("pairs.yaml"))
    subprocess.run([sys.executable, "-m", "dvc", "init", "--no-scm", "-q"], cwd=root, check=True)
    return root


def project_copy(tmp: Path) -> Path:
    """A copy of the project's code, pipeline and tables under ``tmp`` (no data, models or git):
    a fresh interpreter with ``PYTHONPATH`` on it reads the copy's pairs.yaml."""
    root = tmp / "project"
    skip = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for folder in ("dpwa_cli", "stages"):
        shutil.copytree(REPO / folder, root / folder, ignore=skip)
    for name in ("dvc.yaml", "params.yaml", "pairs.yaml", ".dvcignore"):
        shutil.copy2(REPO / name, root / name)
    return root


def write_tiny_project(root: Path) -> Path:
    """:func:`write_project` of the tiny world with every goal model under ``data/goals``."""
    from dpwa_cli.multiwoz.goals import estimate_goal_model, save_goal_model
    from dpwa_cli.sim.world import GOAL_MODEL_NAMES
    from tests.fixtures.tiny_world import TABLES, tiny_split, tiny_vocab

    write_project(root, TABLES, tiny_vocab())
    model = estimate_goal_model(tiny_split())
    for name in GOAL_MODEL_NAMES:
        save_goal_model(model, root / "data/goals" / f"{name}.json")
    return root


def write_env_artifacts(tmp_path: Path) -> tuple[Path, Path, Path]:
    """The tiny world's DB folder, vocabulary and goal split as loose files (no project):
    what ``gym.make(..., db_dir=, vocab_path=, goal_split=)`` reads."""
    import json

    from dpwa_cli.data.convlab import save_split
    from tests.fixtures.tiny_world import TABLES, TAXI, tiny_split, tiny_vocab

    db_dir = tmp_path / "db"
    db_dir.mkdir()
    for domain, data in {**TABLES, "taxi": TAXI}.items():
        (db_dir / f"{domain}_db.json").write_text(json.dumps(data))
    vocab = tmp_path / "actions.json"
    vocab.write_text(json.dumps(tiny_vocab().to_json()))
    split = tmp_path / "goals.json"
    save_split(tiny_split(), split)
    return db_dir, vocab, split
