"""The ``paper`` world (the paper's ConvLab-1 user and evaluator) and external act-level agents.

Unit tests use hand-made goals and acts on the tiny DB of test_session.py; the ``peer`` test
plays the paper's own rule system (../shared/peer/convlab1) inside the paper world.
"""

from __future__ import annotations

import sys

import pytest

from dpwa_cli.errors import DpwaError
from dpwa_cli.sim.external import load_factory, play, play_episode
from dpwa_cli.sim.session import DialogueSession, SessionConfig
from tests.test_session import GOALS, TABLES, tiny_db

# --- external agents ----------------------------------------------------------------------------


class InformAgent:
    """Answers every user request with the first DB row's values of that domain; else reqmore."""

    _ABBR = {"Phone": "phone", "Addr": "address", "Post": "postcode"}

    def __init__(self) -> None:
        self.resets = 0
        self.heard: list[dict] = []

    def reset(self) -> None:
        self.resets += 1

    def respond(self, user_act: dict) -> dict:
        self.heard.append(user_act)
        out: dict = {}
        for key, pairs in user_act.items():
            domain, _, intent = key.partition("-")
            if intent != "Request":
                continue
            row = TABLES[domain.lower()][0]
            out[f"{domain}-Inform"] = [[a, row[self._ABBR[a]]] for a, _ in pairs
                                       if a in self._ABBR]
        user_act.clear()  # an agent mutating its input must not reach the session
        return out or {"general-reqmore": [["none", "none"]]}


def _police_session(**kw) -> DialogueSession:
    police = [g for g in GOALS if g.domains == ["police"]]
    return DialogueSession(tiny_db(), None, None, police, SessionConfig(record=True, **kw))


def test_play_runs_the_agent_against_the_user() -> None:
    agent = InformAgent()
    session = _police_session()
    out = play(agent, session, [1, 2, 3], per_dialogue=True)
    assert agent.resets == 3
    assert out["dialogues"] == 3 and out["complete"] == 1.0 and out["success"] == 1.0
    assert [r["seed"] for r in out["per_dialogue"]] == [1, 2, 3]
    assert all(r["system_actions"] == 1 for r in out["per_dialogue"])
    # the agent cleared the act it was given; the session's log kept the user's request
    assert "Police-Request" in session.log[0]["act"]
    assert agent.heard[0] == {}


def test_play_episode_is_deterministic_and_capped() -> None:
    class Mute:
        def reset(self) -> None:
            pass

        def respond(self, user_act: dict) -> dict:
            return {"general-reqmore": [["none", "none"]]}

    m1 = play_episode(Mute(), _police_session(), 7)
    m2 = play_episode(Mute(), _police_session(), 7)
    assert m1 == m2
    assert not m1.complete and m1.capped and m1.system_actions == 20


def test_play_counts_malformed_acts() -> None:
    class Bad:
        def reset(self) -> None:
            pass

        def respond(self, user_act: dict) -> object:
            return "not an act"

    m = play_episode(Bad(), _police_session(max_turn=6), 0)
    assert m.malformed == m.system_actions == 3


def test_load_factory(tmp_path, monkeypatch) -> None:
    (tmp_path / "my_agents_for_test.py").write_text(
        "class A:\n    def reset(self):\n        pass\n"
        "    def respond(self, act):\n        return {}\n"
        "def make():\n    return A()\nNOT_CALLABLE = 3\n")
    monkeypatch.setattr(sys, "path", list(sys.path))
    factory = load_factory("my_agents_for_test:make", tmp_path)
    assert factory().respond({}) == {}
    for spec, words in [("no_colon", "MODULE:FACTORY"), (":make", "MODULE:FACTORY"),
                        ("nonexistent_mod_xyz:make", "cannot import"),
                        ("my_agents_for_test:missing", "no callable 'missing'"),
                        ("my_agents_for_test:NOT_CALLABLE", "no callable")]:
        with pytest.raises(DpwaError, match=words) as err:
            load_factory(spec, tmp_path)
        assert "\n" not in str(err.value)
    with pytest.raises(DpwaError, match="expected a directory"):
        load_factory("x:y", tmp_path / "absent")

