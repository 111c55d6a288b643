"""Rule policy in both worlds: commits after ``Choice=any`` and instead of repeating an offer, no
booking after ``NotBook``, ``Booking-Book`` with an 8-digit Ref, hospital/police answers, the
route-ignoring paper DB; the judges' factories; and (marker ``peer``) the external judges."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from dpwa_cli.multiwoz.db import Database, booking_ref
from dpwa_cli.multiwoz.dst import RuleDST, ValueNormalizer
from dpwa_cli.sim.rule_policy import RulePolicy
from tests.fixtures.tiny_world import TABLES, TAXI, write_db
from tests.helpers import NONE

REPO = Path(__file__).resolve().parents[1]
PEER = REPO.parent / "shared" / "peer"


def play(dst, policy, *user_acts):
    """Track each user act, answer it and track the answer; the system acts, in order."""
    state, out = dst.init_state(), []
    policy.reset()
    for act in user_acts:
        dst.update_user(state, act)
        sys_act = policy.act(state)
        dst.update_system(state, sys_act)
        out.append(sys_act)
    return state, out


def test_choice_any_commits_to_one_entity(world_db, world_dst):
    _, acts = play(world_dst, RulePolicy(world_db), {"Hotel-Inform": [["Area", "north"]]},
                   {"Hotel-Inform": [["Choice", "any"]]})
    assert acts[0] == {"Hotel-Inform": [["Choice", "2"], ["Name", "a house"]]}
    assert acts[1] == {"Hotel-Inform": [["Name", "a house"]]}
    _, acts = play(world_dst, RulePolicy(world_db),
                   {"Train-Inform": [["Depart", "cambridge"], ["Dest", "ely"]]},
                   {"Train-Inform": [["Choice", "any"]]},
                   {"Train-Inform": [["Leave", "10:00"]]})
    assert acts[0] == {"Train-Inform": [["Choice", "2"]], "Train-Request": [["Day", "?"]]}
    assert acts[1] == {"Train-Inform": [["Id", "TR0001"]]}
    assert acts[2] == {"Train-Inform": [["Id", "TR0003"]]}  # the user takes any: no count again


def test_a_train_is_not_offered_before_its_day(world_db, world_dst):
    # ConvLab-2's user holds the train day back (like a booking slot) and takes any id offered
    _, acts = play(world_dst, RulePolicy(world_db),
                   {"Train-Inform": [["Depart", "cambridge"], ["Dest", "ely"]]},
                   {"Train-Inform": [["Day", "monday"], ["Choice", "any"]]})
    assert acts[0] == {"Train-Inform": [["Choice", "2"]], "Train-Request": [["Day", "?"]]}
    assert acts[1] == {"Train-Inform": [["Id", "TR0001"]]}
    _, acts = play(world_dst, RulePolicy(world_db), {"Train-Inform": [["Depart", "cambridge"]]},
                   {"Train-Inform": [["Dest", "ely"]]})
    assert acts[1] == {"Train-Inform": [["Choice", "2"], ["Id", "TR0001"]]}  # asked once


def test_an_offer_is_never_repeated_identically(world_db, world_dst):
    same = {"Restaurant-Inform": [["Price", "cheap"]]}
    _, acts = play(world_dst, RulePolicy(world_db), same, same, same, same)
    assert acts[0] == {"Restaurant-Inform": [["Choice", "2"], ["Name", "pizza place"]]}
    assert acts[1] == {"Restaurant-Inform": [["Name", "pizza place"]]}
    assert acts[2] == {"Restaurant-Inform": [["Name", "pizza place"]], "general-reqmore": NONE}
    assert all(a != b for a, b in zip(acts, acts[1:], strict=False))
    # a new set of matches is a new offer, with its number of choices
    _, acts = play(world_dst, RulePolicy(world_db), {"Hotel-Inform": [["Area", "north"]]},
                   {"Hotel-Inform": [["Price", "expensive"]]})
    assert acts[1] == {"Hotel-Inform": [["Choice", "1"], ["Name", "b hotel"]]}


def test_no_booking_is_offered_after_notbook(world_db, world_dst):
    policy = RulePolicy(world_db)
    _, acts = play(world_dst, policy, {"Restaurant-Inform": [["Food", "italian"]]},
                   {"Restaurant-Inform": [["NotBook", "none"]]},
                   {"Restaurant-Inform": [["People", "2"]]},
                   {"Restaurant-Inform": [["Day", "monday"], ["Time", "12:00"]]})
    assert not any(k.startswith("Booking-") or k.endswith(("-OfferBook", "-OfferBooked"))
                   for a in acts for k in a)
    # the same dialogue without the NotBook asks for the booking details
    _, acts = play(world_dst, RulePolicy(world_db), {"Restaurant-Inform": [["Food", "italian"]]},
                   {"Restaurant-Inform": [["People", "2"]]})
    assert "Booking-Request" in acts[1]


@pytest.mark.parametrize("opening, booking, domain, row", [
    ({"Hotel-Inform": [["Area", "north"], ["Price", "expensive"]]},
     {"Hotel-Inform": [["People", "2"], ["Day", "monday"], ["Stay", "2"]]}, "hotel", 1),
    ({"Restaurant-Inform": [["Food", "italian"]]},
     {"Restaurant-Inform": [["People", "2"], ["Day", "monday"], ["Time", "12:00"]]},
     "restaurant", 0),
    ({"Train-Inform": [["Depart", "cambridge"], ["Dest", "ely"], ["Day", "friday"],
                       ["Leave", "09:00"]]},
     {"Train-Inform": [["People", "3"]]}, "train", 2),
])
def test_bookings_are_booking_book_with_the_rows_8_digit_ref(world_db, world_dst, opening,
                                                              booking, domain, row):
    state, acts = play(world_dst, RulePolicy(world_db), opening, booking)
    assert acts[1] == {"Booking-Book": [["Ref", booking_ref(row)]]}
    ref = acts[1]["Booking-Book"][0][1]
    assert len(ref) == 8 and ref.isdigit()
    assert state.booked == {domain: row}  # the tracker books cur_domain, as the evaluators do


def test_hospital_and_police_are_answered_from_the_db(world_db, world_dst):
    _, acts = play(world_dst, RulePolicy(world_db),
                   {"Hospital-Inform": NONE + [["Department", "neurology"]]},
                   {"Hospital-Request": [["Phone", "?"], ["Addr", "?"], ["Post", "?"]]})
    assert acts[0] == {"Hospital-Inform": [["Department", "neurology"]]}
    assert acts[1] == {"Hospital-Inform": [["Phone", "01223000032"],
                                           ["Addr", "hills rd , cambridge"], ["Post", "cb20qq"]]}
    _, acts = play(world_dst, RulePolicy(world_db), {"Hospital-Request": [["Post", "?"]]})
    assert acts[0] == {"Hospital-Inform": [["Post", "cb20qq"]]}
    _, acts = play(world_dst, RulePolicy(world_db), {"Police-Inform": NONE},
                   {"Police-Request": [["Addr", "?"], ["Post", "?"], ["Phone", "?"]]})
    assert acts[0] == {"general-reqmore": NONE}
    assert acts[1] == {"Police-Inform": [["Addr", "parkside"], ["Post", "cb11jg"],
                                         ["Phone", "01223000041"]]}


def test_the_paper_db_offers_trains_on_routes_that_do_not_exist():
    # no friday train runs ely -> cambridge; the paper's DB offers the cambridge -> ely one
    opening = {"Train-Inform": [["Depart", "ely"], ["Dest", "cambridge"], ["Day", "friday"]]}
    for honour, expected in ((True, "Train-NoOffer"), (False, "Train-Inform")):
        db = Database(TABLES, TAXI, honour_routes=honour)
        dst = RuleDST(ValueNormalizer.from_database(db), db)
        _, acts = play(dst, RulePolicy(db), opening)
        assert expected in acts[0]


# --- the judges' factories ------------------------------------------------------------------


def test_factories_pick_each_worlds_db(tmp_path, monkeypatch):
    from dpwa_cli.agents import peer_agents

    write_db(tmp_path)
    monkeypatch.setenv("DPWA_DB_DIR", str(tmp_path))
    assert peer_agents.db_dir() == tmp_path
    paper, cl2 = peer_agents.rule_paper(), peer_agents.rule_convlab2()
    assert (paper.db.honour_routes, cl2.db.honour_routes) == (False, True)
    opening = {"Train-Inform": [["Depart", "ely"], ["Dest", "cambridge"], ["Day", "friday"]]}
    assert "Train-Inform" in paper.respond(opening)
    assert "Train-NoOffer" in cl2.respond(opening)
    monkeypatch.setenv("DPWA_WORLD", "convlab2")
    assert peer_agents.rule().db.honour_routes is True
    monkeypatch.setenv("DPWA_WORLD", "mars")
    with pytest.raises(Exception, match="DPWA_WORLD"):
        peer_agents.rule()
    monkeypatch.setenv("DPWA_DB_DIR", str(tmp_path / "missing"))
    with pytest.raises(Exception, match="DPWA_DB_DIR"):
        peer_agents.db_dir()


def test_policy_factory_loads_a_checkpoint_in_the_named_world(tmp_path, monkeypatch):
    import torch

    from dpwa_cli.agents import peer_agents
    from dpwa_cli.agents.checkpoint import save_policy
    from dpwa_cli.agents.networks import mlp
    from dpwa_cli.multiwoz.actions import ActionVocab, reference_prefix
    from dpwa_cli.multiwoz.state import STATE_DIM

    dbdir = write_db(tmp_path / "db")
    vocab = ActionVocab(reference_prefix() + [("Booking-Book-Ref", "general-reqmore-none")])
    (tmp_path / "actions.json").write_text(json.dumps(vocab.to_json()))
    net = mlp([STATE_DIM, 8, len(vocab)], torch.Generator().manual_seed(0))
    save_policy(tmp_path / "best.pt", net.state_dict(), "ppo", 0, {})
    monkeypatch.delenv("DPWA_POLICY_DIR", raising=False)
    with pytest.raises(Exception, match="DPWA_POLICY_DIR"):
        peer_agents.policy()
    monkeypatch.setenv("DPWA_POLICY_DIR", str(tmp_path))
    monkeypatch.setenv("DPWA_DB_DIR", str(dbdir))
    monkeypatch.setenv("DPWA_VOCAB", str(tmp_path / "actions.json"))
    monkeypatch.setenv("DPWA_WORLD", "paper")
    agent = peer_agents.policy()
    assert agent.db.honour_routes is False and agent.meta["world"] == "paper"
    act = agent.respond({"Hotel-Inform": [["Area", "east"]]})
    assert isinstance(act, dict) and agent.last_action is not None


# --- the external judges (../shared/peer) -----------------------------------------------------

def _judge(args: list[str], cwd: Path) -> dict:
    proc = subprocess.run([sys.executable, *args, "--agent-path", str(REPO), "--seed", "20200202",
                           "--json"], cwd=cwd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


@pytest.mark.peer
@pytest.mark.slow
def test_rule_paper_under_the_papers_own_judge(tmp_path):
    if not (PEER / "convlab1" / "crosscheck_cl1.py").is_file():
        pytest.skip(f"external judges not found at {PEER}")
    out = _judge([str(PEER / "convlab1" / "crosscheck_cl1.py"), "--convlab1",
                  str(PEER / "convlab1" / "tree"), "--agent",
                  "dpwa_cli.agents.peer_agents:rule_paper", "--dialogues", "50"], tmp_path)
    assert out["dialogues"] == 50
    assert out["complete"] >= 0.95 and out["success"] >= 0.95, out


@pytest.mark.peer
@pytest.mark.slow
def test_rule_convlab2_under_convlab2s_judge(tmp_path):
    if not (PEER / "crosscheck_cl2.py").is_file():
        pytest.skip(f"external judges not found at {PEER}")
    pytest.importorskip("fuzzywuzzy")
    out = _judge([str(PEER / "crosscheck_cl2.py"), "--convlab2", str(PEER / "convlab2"),
                  "--agent", "dpwa_cli.agents.peer_agents:rule_convlab2", "--dialogues", "30"],
                 tmp_path)
    assert out["dialogues"] == 30 and out["success"] >= 0.9, out
