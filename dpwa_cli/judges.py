"""Score a dpwa agent under the external judges in ``../shared/peer`` (code nobody here wrote).

Two judges, each a harness that plays an act-level system agent (``MODULE:FACTORY`` with
``reset()`` / ``respond(user_act)``) against real user-simulator and evaluator code:

* ``convlab1``: the paper's own ConvLab-1 fork (``peer/convlab1/crosscheck_cl1.py``), whose
  ``complete`` is what the paper reports as success and ``success`` its strict evaluator;
* ``convlab2``: ConvLab-2's agenda user and ``MultiWozEvaluator`` (``peer/crosscheck_cl2.py``).

The agent runs in the world that judge reproduces (``paper`` for convlab1, ``convlab2`` for
convlab2), built by :mod:`dpwa_cli.agents.peer_agents` from environment variables, in a harness
subprocess started from a scratch directory (ConvLab-2's tracker writes a log file into its
working directory).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from dpwa_cli.digests import MODEL_HASH, file_sha256
from dpwa_cli.errors import DpwaError
from dpwa_cli.layout import RULE_AGENT, SEED_DIR_NAME, WARM_START, Layout, judged_model

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PEER = REPO_ROOT.parent / "shared" / "peer"


@dataclass(frozen=True)
class Judge:
    """Where a judge's harness and code tree are, relative to the peer folder."""

    name: str
    script: str
    tree_flag: str
    tree: str
    world: str       # the dpwa world that reproduces this judge's simulator


JUDGES: dict[str, Judge] = {
    "convlab1": Judge("convlab1", "convlab1/crosscheck_cl1.py", "--convlab1", "convlab1/tree",
                      "paper"),
    "convlab2": Judge("convlab2", "crosscheck_cl2.py", "--convlab2", "convlab2", "convlab2"),
}
#: the metrics kept from a harness's JSON
KEPT = ("complete", "success", "book_rate", "inform_P", "inform_R", "inform_F1", "sys_turns",
        "dialogues", "seed")


def get_judge(name: str) -> Judge:
    judge = JUDGES.get(name)
    if judge is None:
        raise DpwaError(f"judge: expected one of {', '.join(JUDGES)}, got {name!r}")
    return judge


def agent_spec(agent: str, root: Path) -> tuple[str, dict[str, str]]:
    """The factory and environment for ``agent``: ``rule``, ``warm-start`` or a trained policy
    directory (a :meth:`~dpwa_cli.layout.Layout.seed_dir`, relative to ``root``)."""
    layout = Layout(root)
    env: dict[str, str] = {}  # the DB and vocabulary of the project at ``root``
    for var, path in (("DPWA_DB_DIR", layout.db_dir), ("DPWA_VOCAB", layout.vocab)):
        if path.exists():
            env[var] = str(path.resolve())
    if agent == "rule":
        return "dpwa_cli.agents.peer_agents:rule_{world}", env
    path = layout.warm_start if agent == WARM_START else root / agent
    if not path.exists():
        raise DpwaError(f"{path}: no such trained policy (expected rule, {WARM_START} or "
                        f"{SEED_DIR_NAME})")
    return "dpwa_cli.agents.peer_agents:policy", {**env, "DPWA_POLICY_DIR": str(path.resolve())}


def run_judge(judge_name: str, agent: str, *, root: Path = REPO_ROOT, dialogues: int = 500,
              seed: int = 20200202, peer_dir: Path = DEFAULT_PEER,
              timeout: float = 1800.0) -> dict:
    """Play ``agent`` (see :func:`agent_spec`) under one judge; its metrics as a dict."""
    judge = get_judge(judge_name)
    spec, env_extra = agent_spec(agent, Path(root))
    model_hash = current_hash(agent, Path(root))  # before playing: the file the judge loads
    result = run_harness(judge_name, spec.format(world=judge.world), REPO_ROOT,
                         {**env_extra, "DPWA_WORLD": judge.world, "PYTHONPATH": str(REPO_ROOT)},
                         dialogues=dialogues, seed=seed, peer_dir=peer_dir, timeout=timeout)
    return {"judge": judge_name, "agent": agent, "world": judge.world, **result,
            **({MODEL_HASH: model_hash} if model_hash is not None else {})}


def current_hash(agent: str, root: Path) -> str | None:
    """The content hash of the model ``agent`` names in the project at ``root`` now (None: the
    rule policy, which has no model, or no such file)."""
    model = judged_model(agent, root)
    return file_sha256(model) if model is not None else None


def is_current(entry: object, agent: str, root: Path, dialogues: int, seed: int) -> bool:
    """Whether a judge entry already scores what a run would: the same dialogues and seed, and
    the model's hash as it is now (the rule policy, having no model, by the settings alone)."""
    if not isinstance(entry, dict) or (entry.get("dialogues"), entry.get("seed")) != (
            dialogues, seed):
        return False
    if agent == RULE_AGENT:
        return True
    now = current_hash(agent, root)
    return now is not None and entry.get(MODEL_HASH) == now


def run_harness(judge_name: str, spec: str, agent_path: Path, env_extra: dict[str, str], *,
                dialogues: int = 500, seed: int = 20200202, peer_dir: Path = DEFAULT_PEER,
                timeout: float = 1800.0) -> dict:
    """Run one judge's harness on the factory ``spec`` (``MODULE:FACTORY`` on ``agent_path``);
    the :data:`KEPT` metrics of its JSON result."""
    judge = get_judge(judge_name)
    script = Path(peer_dir) / judge.script
    if not script.exists():
        raise DpwaError(f"{script}: judge harness not found (expected ../shared/peer)")
    if dialogues < 1:
        raise DpwaError(f"--dialogues: expected a positive count, got {dialogues}")
    cmd = [sys.executable, str(script), judge.tree_flag, str(Path(peer_dir) / judge.tree),
           "--agent", spec, "--agent-path", str(agent_path), "--dialogues", str(dialogues),
           "--seed", str(seed), "--json"]
    with tempfile.TemporaryDirectory(prefix="dpwa-judge-") as scratch:
        try:
            done = subprocess.run(cmd, cwd=scratch, env={**os.environ, **env_extra},
                                  capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise DpwaError(f"judge {judge_name}: no result within {timeout:.0f} s") from None
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise DpwaError(f"judge {judge_name} on {spec}: harness failed: {tail}")
    for line in reversed(done.stdout.strip().splitlines()):
        if line.startswith("{"):
            result = json.loads(line)
            kept = {k: result.get(k) for k in KEPT}
            if kept["sys_turns"] is None:  # ConvLab-2's harness calls it avg_turns
                kept["sys_turns"] = result.get("avg_turns")
            return kept
    raise DpwaError(f"judge {judge_name} on {spec}: no JSON result in the harness output")


def load_judges(path: Path) -> dict:
    """The judge file ``path`` as agent -> judge -> entry ({} when it does not exist yet)."""
    from dpwa_cli import json_files

    if not Path(path).exists():
        return {}
    data = json_files.read(path, "judge results file")
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise DpwaError(f"{path}: expected a JSON object of agent -> judge -> metrics")
    return data


def merge_results(path: Path, results: list[dict]) -> dict:
    """Add ``results`` to the judge file ``path`` (keyed by agent, then judge); written atomically."""
    from dpwa_cli.atomic import write_text

    data = load_judges(path)
    for r in results:
        data.setdefault(r["agent"], {})[r["judge"]] = r
    write_text(path, json.dumps(data, indent=1, sort_keys=True) + "\n")
    return data
