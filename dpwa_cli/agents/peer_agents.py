"""Agent factories for the external judges in ``../shared/peer`` (``--agent MODULE:FACTORY``).

The judges import a zero-argument factory and talk to the object it returns through ``reset()``
and ``respond(user_act) -> system_act`` (ConvLab act dicts), which is :class:`SystemAgent`'s
interface. Each factory builds the agent in one world's DB (DESIGN §3 "Worlds"):

* :func:`rule_paper`: the rule system in the paper's world (train routes ignored, as the paper's
  DB query; bookings said so that the paper's evaluator credits them);
* :func:`rule_convlab2`: the rule system in ConvLab-2's world (routes honoured);
* :func:`policy`: a trained policy (``DPWA_POLICY_DIR``) in the world named by ``DPWA_WORLD``.

The DB directory is ``DPWA_DB_DIR`` if set, else the repository's ``data/raw/multiwoz/db`` when
it exists, else ``../shared/multiwoz/db`` next to the repository; both are found from this file,
not the working directory, because the judges run from anywhere.
"""

from __future__ import annotations

import os
from pathlib import Path

from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.db import Database
from dpwa_cli.sim.world import get_world

REPO_ROOT = Path(__file__).resolve().parents[2]
DB_ENV, POLICY_ENV, WORLD_ENV = "DPWA_DB_DIR", "DPWA_POLICY_DIR", "DPWA_WORLD"


def db_dir() -> Path:
    """The DB directory: ``$DPWA_DB_DIR``, else the repo's fetched copy, else the shared mirror."""
    env = os.environ.get(DB_ENV)
    if env:
        path = Path(env)
        if not path.is_dir():
            raise DpwaError(f"{DB_ENV}={env}: database directory not found")
        return path
    local = REPO_ROOT / "data" / "raw" / "multiwoz" / "db"
    if local.is_dir():
        return local
    shared = REPO_ROOT.parent / "shared" / "multiwoz" / "db"
    if shared.is_dir():
        return shared
    raise DpwaError(f"{local}: database directory not found (nor {shared}); set {DB_ENV}")


_DBS: dict[tuple[str, bool], Database] = {}


def world_db(world: str) -> Database:
    """The DB of world ``world`` (its train-route rule), loaded once per process."""
    honour = get_world(world, WORLD_ENV).honour_routes
    path = db_dir()
    key = (str(path), honour)
    db = _DBS.get(key)
    if db is None:
        db = _DBS[key] = Database.load(path, honour_routes=honour)
    return db


def _rule(world: str):
    from dpwa_cli.agents.system_agent import RuleAgent

    agent = RuleAgent(world_db(world), name=f"rule-{world}")
    agent.meta = {"algorithm": "rule", "world": world}
    return agent


def rule_paper():
    """The rule system in the paper's world (route-ignoring DB)."""
    return _rule("paper")


def rule_convlab2():
    """The rule system in ConvLab-2's world (routes honoured)."""
    return _rule("convlab2")


def policy():
    """The trained policy in ``$DPWA_POLICY_DIR`` (best.pt), in world ``$DPWA_WORLD``
    (default ``paper``); the vocabulary is the repo's ``data/vocab/actions.json``."""
    from dpwa_cli.agents.system_agent import DEFAULT_VOCAB, load

    pdir = os.environ.get(POLICY_ENV)
    if not pdir:
        raise DpwaError(f"{POLICY_ENV}: set it to a trained policy directory "
                        "(models/policy/<pair>/seed<k>/)")
    world = os.environ.get(WORLD_ENV, "paper")
    get_world(world, WORLD_ENV)
    path = Path(pdir)
    if not path.is_absolute():
        path = REPO_ROOT / path
    return load(path, db_dir=db_dir(), vocab_path=REPO_ROOT / DEFAULT_VOCAB)


__all__ = ["db_dir", "policy", "rule_convlab2", "rule_paper", "world_db"]
