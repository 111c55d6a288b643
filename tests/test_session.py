"""DialogueSession: seeding, the step order, metrics, the turn cap, malformed acts, simulate
(in the tests' tiny world, tests/fixtures/tiny_world.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dpwa_cli.data.convlab import load_split
from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.actions import build_vocab, counts_from_dialogues
from dpwa_cli.multiwoz.db import Database
from dpwa_cli.multiwoz.goals import estimate_goal_model
from dpwa_cli.multiwoz.state import STATE_DIM
from dpwa_cli.sim.env import SimResources
from dpwa_cli.sim.session import (
    DialogueSession,
    EpisodeMetrics,
    SessionConfig,
    derive_seed,
    episode_seeds,
    format_dialogue,
    random_policy,
    rule_policy,
    run_episode,
    simulate,
    well_formed,
)
from tests.fixtures.tiny_world import GOALS, tiny_resources


def _session(fixed_res: SimResources, record: bool = True, **kw) -> DialogueSession:
    return fixed_res.session(SessionConfig(record=record, **kw))


# --- tests ------------------------------------------------------------------------------------

def test_derived_seeds_are_stable_and_distinct() -> None:
    assert derive_seed(1, "goal") == derive_seed(1, "goal")
    assert len({derive_seed(1, "goal"), derive_seed(1, "user"), derive_seed(2, "goal")}) == 3
    assert 0 <= derive_seed(-5, "user") < 2**63
    assert episode_seeds(3, 4) == episode_seeds(3, 5)[:4]


def test_reset_opening_state_and_goal_index(fixed_res: SimResources) -> None:
    s = _session(fixed_res)
    state = s.reset(5)
    assert s.goal is GOALS[5 % len(GOALS)]
    assert state is s.state and not s.done and s.system_actions == 0
    assert s.obs.shape == (STATE_DIM,) and s.obs.dtype.name == "uint8"
    assert s.obs.any()
    assert state.user_act == s.last_user_act and s.log == [{"speaker": "user",
                                                            "act": s.last_user_act}]


def test_same_seed_same_dialogue_and_metrics(fixed_res: SimResources) -> None:
    def play(seed: int) -> tuple[list, EpisodeMetrics, list]:
        s = _session(fixed_res)
        obs = []
        s.reset(seed)
        act = random_policy(derive_seed(seed, "policy"), len(fixed_res.vocab))
        done = False
        while not done:
            obs.append(s.obs.copy())
            _, done = act(s)
        return s.log, s.metrics(), obs

    for seed in range(8):
        log1, m1, obs1 = play(seed)
        log2, m2, obs2 = play(seed)
        assert log1 == log2 and m1 == m2
        assert all((a == b).all() for a, b in zip(obs1, obs2, strict=True))


def test_rule_policy_on_tiny_goals(fixed_res: SimResources) -> None:
    s = _session(fixed_res)
    policy = rule_policy(fixed_res.db)
    results = [run_episode(s, seed, policy) for seed in range(len(GOALS))]
    for m in results:
        assert m.turns == 2 * m.system_actions + 1
        assert 1 <= m.system_actions <= 20 and m.malformed == 0
    first = results[0]  # restaurant with a booking: the rule policy books the right entity
    assert first.success and first.complete and first.book_rate == 1.0
    assert first.inform_recall == 1.0


def test_turn_cap_ends_the_dialogue(fixed_res: SimResources) -> None:
    s = _session(fixed_res, record=False)
    s.reset(0)
    done, steps = False, 0
    while not done:
        _, done = s.step_act({"general-reqmore": [["none", "none"]]})
        steps += 1
    m = s.metrics()
    assert steps == 20 and m.capped and m.system_actions == 20 and m.turns == 41
    assert not m.success and not m.complete
    with pytest.raises(DpwaError, match="reset"):
        s.step_act({})


def test_shorter_cap_follows_max_turn(fixed_res: SimResources) -> None:
    s = _session(fixed_res, record=False, max_turn=10)
    m = run_episode(s, 1, lambda sess: sess.step_act({}))
    assert m.system_actions == 5 and m.capped


BAD_ACTS = [
    "not a dict",
    {"Foo-Inform": [["Area", "north"]]},
    {"Hotel-Inform": [["Bogus", "x"]]},
    {"Hotel-Inform": [["Area", 3]]},
    {"Hotel-Inform": "x"},
    {"Hotel-Inform": [["Area"]]},
    {"Hotel-Dance": [["Area", "north"]]},
    {3: []},
]


def test_malformed_acts_count_and_act_as_empty(fixed_res: SimResources) -> None:
    for bad in BAD_ACTS:
        assert not well_formed(bad)
    assert well_formed({"general-thank": [["none", "none"]], "Police-Inform": [["none", "x"]]})
    bad_index = [i for i, e in enumerate(fixed_res.vocab.entries)
                 if e in (("Hotel-Inform-Stay",), ("Hotel-Frobnicate-Area",))]
    assert len(bad_index) == 2
    a, b = _session(fixed_res), _session(fixed_res)
    a.reset(1)
    b.reset(1)
    for k, bad in enumerate(BAD_ACTS + bad_index):
        if isinstance(bad, int):
            _, done_a = a.step_index(bad)
        else:
            _, done_a = a.step_act(bad)
        _, done_b = b.step_act({})
        assert (a.obs == b.obs).all() and a.last_user_act == b.last_user_act
        assert done_a == done_b and a.malformed == k + 1 and b.malformed == 0
        assert a.last_system_act == {}
    while not a.done:
        a.step_act(BAD_ACTS[0])
    assert a.metrics().malformed == a.system_actions
    assert "[malformed -> empty]" in format_dialogue(a.log)[1]


def test_metrics_need_a_finished_episode(fixed_res: SimResources) -> None:
    s = _session(fixed_res)
    with pytest.raises(DpwaError, match="finished"):
        s.metrics()
    s.reset(0)
    with pytest.raises(DpwaError, match="finished"):
        s.metrics()


def test_goal_model_sessions_are_seeded(fixed_res: SimResources) -> None:
    gm = tiny_resources(goal_model=True)
    s = gm.session()
    goals = [s.goal_for(seed) for seed in range(6)]
    assert goals == [s.goal_for(seed) for seed in range(6)]
    m = run_episode(s, 0, rule_policy(gm.db))
    assert m.system_actions >= 1


def test_simulate_is_deterministic(fixed_res: SimResources) -> None:
    kw = dict(db=fixed_res.db, vocab=fixed_res.vocab, goals=fixed_res.goals, decoder=fixed_res.decoder,
              normalizer=fixed_res.normalizer)
    r1 = simulate("random", 12, 3, **kw)
    assert r1 == simulate("random", 12, 3, **kw)
    assert r1["dialogues"] == 12 and 0 <= r1["success"] <= 1
    assert set(r1) >= {"success", "complete", "inform_precision", "inform_recall", "inform_f1",
                       "book_rate", "turns", "system_actions", "malformed"}
    rule = simulate("rule", 4, 0, seeds=range(4), **kw)
    assert rule["dialogues"] == 4 and rule["turns"] == 2 * rule["system_actions"] + 1
    with pytest.raises(DpwaError, match="policy"):
        simulate("greedy", 1, 0, **kw)


def test_format_dialogue_lines(fixed_res: SimResources) -> None:
    s = _session(fixed_res)
    run_episode(s, 0, rule_policy(fixed_res.db))
    lines = format_dialogue(s.log)
    assert len(lines) == len(s.log) == s.metrics().turns
    assert lines[0].startswith(" 0 user   Restaurant-Inform(")
    assert lines[1].split()[1] == "system"


@pytest.fixture(scope="module")
def real(mirror_dir: Path) -> SimResources:
    val = load_split(mirror_dir / "val.json.zip")
    return SimResources.build(Database.load(mirror_dir / "db"),
                              build_vocab(counts_from_dialogues(val)), estimate_goal_model(val))


@pytest.mark.mirror
@pytest.mark.slow
def test_rule_policy_succeeds_on_the_real_db(real: SimResources) -> None:
    kw = dict(db=real.db, vocab=real.vocab, goals=real.goals, decoder=real.decoder,
              normalizer=real.normalizer)
    rule = simulate("rule", 200, 0, **kw)
    assert rule["success"] >= 0.9 and rule["complete"] >= 0.9 and rule["malformed"] == 0
    rand = simulate("random", 50, 0, **kw)
    assert rand["success"] < rule["success"] and rand["system_actions"] > rule["system_actions"]
