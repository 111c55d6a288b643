"""Synthetic ConvLab dialogues (load_split / replay_split round trip) and the goals stage."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dpwa_cli.data.convlab import load_split, save_split
from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.db import Database
from dpwa_cli.multiwoz.dst import RuleDST, ValueNormalizer
from dpwa_cli.multiwoz.goals import goal_from_dialogue, load_goal_model
from dpwa_cli.multiwoz.replay import replay_split
from dpwa_cli.pipeline import goals as goals_stage
from dpwa_cli.sim.synth import METADATA_LAYOUT, save, synthesise
from tests.fixtures.tiny_world import GOALS, tiny_db, tiny_split, tiny_vocab


def _replay(dialogues: dict, db: Database):
    return replay_split(dialogues, RuleDST(ValueNormalizer.from_database(db), db), db)


def test_synth_round_trips_through_load_and_replay(tmp_path: Path) -> None:
    db = tiny_db()
    out = synthesise(6, 0, db, goal_model=GOALS)
    assert list(out) == [f"SYN{i:05d}" for i in range(6)]
    assert out == synthesise(6, 0, db, goal_model=GOALS)
    path = tmp_path / "syn.json.zip"
    save(out, path)
    loaded = load_split(path)
    assert loaded == json.loads(json.dumps(out))
    for d in loaded.values():
        log = d["log"]
        assert len(log) % 2 == 0 and log[-1]["dialog_act"]
        assert all(t["span_info"] == [] for t in log)
        assert all(t["metadata"] == {} for t in log[0::2])
        for t in log[1::2]:
            assert list(t["metadata"]) == list(METADATA_LAYOUT)
    first = goal_from_dialogue(loaded["SYN00000"])
    assert first.spec in [g.spec for g in GOALS]
    rows, stats = _replay(loaded, db)
    assert stats.dialogues == 6 and stats.rows == stats.system_turns > 0
    assert stats.agreement.as_metrics()["dst_joint_accuracy"] == 1.0


def test_synth_booking_metadata_and_random_policy() -> None:
    db = tiny_db()
    out = synthesise(12, 1, db, goal_model=GOALS)
    booked = [(dom, b) for d in out.values() for t in d["log"][1::2]
              for dom, parts in t["metadata"].items() for b in parts["book"]["booked"]]
    assert booked
    for dom, b in booked:
        assert dom in ("restaurant", "hotel", "train") and len(b["reference"]) == 8
        assert b["trainID" if dom == "train" else "name"]
    rand = synthesise(3, 2, db, tiny_vocab(), GOALS, policy="random")
    assert all(d["log"][-1]["dialog_act"] == {"general-bye": [["none", "none"]]}
               for d in rand.values())
    with pytest.raises(DpwaError, match="vocabulary"):
        synthesise(1, 0, db, goal_model=GOALS, policy="random")
    with pytest.raises(DpwaError, match="policy"):
        synthesise(1, 0, db, goal_model=GOALS, policy="oracle")


def test_goals_stage_writes_the_model(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    save_split(tiny_split(), raw / "train.json.zip")
    p = {"data": {"split_map": "x", "split_maps": {"x": {
        "train": "train.json.zip", "val": "val.json.zip", "test": "test.json.zip"}}}}
    out = tmp_path / "goals" / "goal_model.json"
    model = goals_stage.run(p, raw, out)
    assert load_goal_model(out).to_json() == model.to_json()
    assert model.n_dialogues == len(GOALS)
    with pytest.raises(DpwaError, match="split_map"):
        goals_stage.run({"data": {"split_map": "y", "split_maps": {}}}, raw, out)


@pytest.mark.mirror
@pytest.mark.slow
def test_synth_on_the_real_db_replays_exactly(tmp_path: Path, mirror_dir: Path) -> None:
    from dpwa_cli.multiwoz.goals import estimate_goal_model

    db = Database.load(mirror_dir / "db")
    model = estimate_goal_model(load_split(mirror_dir / "val.json.zip"))
    out = synthesise(40, 0, db, goal_model=model)
    path = tmp_path / "syn.json"
    save(out, path)
    rows, stats = _replay(load_split(path), db)
    assert stats.rows == stats.system_turns
    assert stats.agreement.as_metrics()["dst_joint_accuracy"] == 1.0
