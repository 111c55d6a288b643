"""The agent API for other toolkits: ``dpwa_cli.agents.load`` of a trained policy, the warm start
and the rule system from any working directory, without gymnasium; user acts checked against the
ontology; acts the tracker ignores listed in ``last_unknown``. Uses the tiny world of
tests/fixtures/tiny_world.py, laid out as a project directory (dvc.yaml, data/, models/)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import dpwa_cli.agents as agents
from dpwa_cli.agents.checkpoint import save_policy
from dpwa_cli.agents.networks import mlp
from dpwa_cli.agents.system_agent import PolicyAgent, RuleAgent, check_user_act
from dpwa_cli.errors import DpwaError
from tests.fixtures.tiny_world import TABLES, tiny_vocab
from tests.helpers import write_project

REPO = Path(__file__).resolve().parents[1]
N_ACTIONS = len(tiny_vocab())
POLICY = "models/policy/dqn-human/seed0"
ASK = {"Hotel-Inform": [["Area", "north"], ["Stars", "4"]]}


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A project root as the pipeline leaves it: dvc.yaml, the DB, the vocabulary, a trained-like
    policy run and the warm start."""
    root = write_project(tmp_path_factory.mktemp("project"), TABLES, tiny_vocab())
    gen = torch.Generator().manual_seed(3)
    save_policy(root / POLICY / "best.pt", mlp([392, 16, N_ACTIONS], gen).state_dict(), "dqn",
                123, {"success": 0.5})
    save_policy(root / "models/pretrain/policy.pt", mlp([392, 16, N_ACTIONS], gen).state_dict(),
                "supervised", 0, {})
    return root


@pytest.fixture()
def elsewhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A working directory outside the project."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_policy_warm_start_and_rule_from_another_directory(project: Path, elsewhere: Path) -> None:
    policy = agents.load(str(project / POLICY))
    assert isinstance(policy, PolicyAgent) and policy.meta["frames"] == 123
    assert policy.meta["db_dir"] == str(project / "data/raw/multiwoz/db")
    assert policy.meta["vocab"] == str(project / "data/vocab/actions.json")
    warm = agents.load("warm-start", root=project)
    assert isinstance(warm, PolicyAgent) and warm.meta["algorithm"] == "supervised"
    assert warm.meta["checkpoint"] == str(project / "models/pretrain/policy.pt")
    rule = agents.load("rule", root=str(project))
    assert isinstance(rule, RuleAgent)
    for agent in (policy, warm, rule):
        agent.reset()
        act = agent.respond(ASK)
        assert isinstance(act, dict) and agent.turns == 1
        assert agent.state.belief["hotel"]["semi"]["area"] == "north"
    assert rule.last_act  # the rule system always says something to an inform
    # the root is also found from a directory inside the project
    os.chdir(project / "models")
    assert agents.load("rule").meta["db_dir"] == str(project / "data/raw/multiwoz/db")
    assert agents.load(POLICY.split("/", 1)[1]).meta["frames"] == 123


def test_load_errors_are_one_line(project: Path, elsewhere: Path) -> None:
    with pytest.raises(DpwaError, match="no dvc.yaml here or in a parent"):
        agents.load("rule")
    with pytest.raises(DpwaError, match="expected the dpwa project directory"):
        agents.load("rule", root=elsewhere)
    with pytest.raises(DpwaError, match="not found .*one of rule, warm-start"):
        agents.load("rules", root=project)
    with pytest.raises(DpwaError, match="^world: expected one of paper, convlab2, got 'moon'"):
        agents.load("rule", root=project, world="moon")
    with pytest.raises(DpwaError, match="models/pretrain/policy.pt: no warm-start policy"):
        agents.load("warm-start", root=_bare_project(elsewhere))


def _bare_project(where: Path) -> Path:
    """A project with a DB and no models."""
    root = where / "bare"
    root.mkdir()
    return write_project(root, TABLES, tiny_vocab())


def test_world_picks_the_db_route_rule(project: Path) -> None:
    assert agents.load("rule", root=project).db.honour_routes is True  # dpwa's own rules
    paper = agents.load("rule", root=project, world="paper")
    assert paper.db.honour_routes is False and paper.meta["world"] == "paper"
    assert agents.load(project / POLICY, world="convlab2").db.honour_routes is True
    assert agents.load_rule(root=project, world="paper").db.honour_routes is False


@pytest.mark.parametrize("act, named", [
    ({"Spaceship-Inform": [["Warp", "9"]]}, "'Spaceship-Inform': unknown domain 'Spaceship'"),
    ({"hotel-inform": [["Area", "north"]]}, "'hotel-inform': unknown domain 'hotel'"),
    ({"Hotel-Fly": [["Area", "north"]]}, "'Hotel-Fly': unknown intent 'Fly'"),
    ({"Hotel-Inform": [["Warp", "9"]]}, "'Hotel-Inform': unknown slot 'Warp'"),
    ({"general-thank": [["Area", "x"]]}, "'general-thank': unknown slot 'Area'"),
])
def test_acts_outside_the_ontology_are_refused(project: Path, act: dict, named: str) -> None:
    agent = agents.load("rule", root=project)
    with pytest.raises(DpwaError) as err:
        agent.respond(act)
    assert named in str(err.value) and "\n" not in str(err.value)
    assert str(err.value).startswith("user act ")
    assert agent.turns == 0  # nothing was tracked


def test_integer_values_are_taken_as_strings(project: Path) -> None:
    assert check_user_act({"Hotel-Inform": [["Stars", 4]], "general-thank": [("none", "none")]}) \
        == {"Hotel-Inform": [["Stars", "4"]], "general-thank": [["none", "none"]]}
    agent = agents.load("rule", root=project)
    agent.respond({"Hotel-Inform": [["Stars", 4], ["People", 2]]})
    assert agent.state.belief["hotel"]["semi"]["stars"] == "4"
    assert agent.state.belief["hotel"]["book"]["people"] == "2"


def test_pairs_the_tracker_ignores_are_counted(project: Path) -> None:
    agent = agents.load("rule", root=project)
    agent.respond({"Hotel-Inform": [["Area", "north"], ["Phone", "01223"]],
                   "Booking-Inform": [["People", "2"]], "general-greet": [["none", "none"]]})
    assert agent.last_unknown == [("Hotel-Inform", "Phone", "01223"),
                                  ("Booking-Inform", "People", "2")]
    agent.respond({"Hotel-Inform": [["Area", "north"]], "Hotel-Request": [["Addr", "?"]]})
    assert agent.last_unknown == []  # a repeated inform is understood
    agent.respond({"Hotel-Inform": [["NotBook", "none"], ["Choice", "any"]]})
    # whatever the tracker records (ConvLab-2's NotBook / Choice=any) is understood, the rest not
    state = vars(agent.state)
    expected = [("Hotel-Inform", slot, value) for slot, value, field in
                (("NotBook", "none", "notbook"), ("Choice", "any", "choice_any"))
                if "hotel" not in state.get(field, ())]
    assert agent.last_unknown == expected
    assert agent.unknown == 2 + len(expected)
    agent.reset()
    assert agent.unknown == 0 and agent.last_unknown == []


@pytest.mark.slow
def test_no_gymnasium_on_the_agent_path(project: Path, tmp_path: Path) -> None:
    code = (
        "import sys, dpwa_cli.agents as agents\n"
        f"for a in (agents.load({str(project / POLICY)!r}), agents.load('rule', root={str(project)!r})):\n"
        "    a.reset(); a.respond({'Hotel-Inform': [['Area', 'north']]})\n"
        "print('gymnasium' in sys.modules)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, text=True,
                         capture_output=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
