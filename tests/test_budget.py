"""The families' own frame budgets: ``ppo.frames`` reaches every PPO-family pair (PPO, GAIL,
AIRL, supervised) and no DQN pair, ``transfer.frames`` the transfer pairs only; null falls back
to ``train.frames``, and the schema keeps each to its group."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from dpwa_cli import params
from dpwa_cli.agents import registry
from dpwa_cli.errors import DpwaError
from dpwa_cli.params_schema import validate
from dpwa_cli.pipeline.train import config_for
from tests.helpers import repo_params

REPO = Path(__file__).resolve().parents[1]
PPO_FAMILY = ("ppo-human", "ppo-gan-vae", "gail-adv", "airl-adv", "supervised-tf")
DQN_FAMILY = ("dqn-human", "wdqn-gan-ae", "wdqn-keep-human", "transfer-dqn-gan-vae-nohotel")


def frames_of(p: dict, pair: str) -> int:
    return config_for(p, registry.pair_from_name(pair)).max_frames


def test_null_family_budget_is_train_frames():
    p = repo_params({"train.frames": 1234})
    assert params.get(p, "ppo.frames") is None
    assert {frames_of(p, pair) for pair in PPO_FAMILY + DQN_FAMILY} == {1234}


def test_family_budget_reaches_the_ppo_family_only():
    p = repo_params({"train.frames": 1000, "ppo.frames": 3000})
    validate(p)
    assert {pair: frames_of(p, pair) for pair in PPO_FAMILY} == dict.fromkeys(PPO_FAMILY, 3000)
    assert {pair: frames_of(p, pair) for pair in DQN_FAMILY} == dict.fromkeys(DQN_FAMILY, 1000)


def test_transfer_budget_reaches_the_transfer_pairs_only():
    p = repo_params({"train.frames": 1000, "ppo.frames": 3000, "transfer.frames": 200})
    validate(p)
    transfer = [pair for pair in DQN_FAMILY if pair.startswith("transfer-")]
    assert {pair: frames_of(p, pair) for pair in DQN_FAMILY} == {
        pair: 200 if pair in transfer else 1000 for pair in DQN_FAMILY}
    assert {frames_of(p, pair) for pair in PPO_FAMILY} == {3000}


@pytest.mark.parametrize("key, value, expected", [
    ("transfer.frames", 0, "transfer.frames"),
    ("ppo.frames", 0, "ppo.frames"),
    ("ppo.frames", "many", "ppo.frames"),
    ("gail.frames", 3000, "gail.frames"),
])
def test_schema_keeps_the_family_budget_positive_and_in_the_ppo_group(key, value, expected):
    p = repo_params({key: value})
    with pytest.raises(DpwaError) as info:
        validate(p)
    assert expected in str(info.value) and "\n" not in str(info.value)


def test_only_ppo_family_pairs_depend_on_the_ppo_group():
    """dvc.yaml's train stages list their pair's `algorithm` params group (pairs.yaml): the PPO
    family's is `ppo`, the DQN family's `dqn`, so `ppo.frames` re-runs no DQN pair."""
    dvc = yaml.safe_load((REPO / "dvc.yaml").read_text())
    pairs = yaml.safe_load((REPO / "pairs.yaml").read_text())["pairs"]
    train = dvc["stages"]["train"]["do"]
    assert "${item.algorithm}" in train["params"]
    groups = {name: spec["algorithm"] for name, spec in pairs.items()}
    assert {groups[p] for p in PPO_FAMILY} == {"ppo"}
    assert {g for name, g in groups.items() if name not in PPO_FAMILY} == {"dqn"}


RULE_PAIRS = ("wdqn-rule-human", "wdqn-rule-gan-ae", "wdqn-keep-rule-human",
              "wdqn-keep-rule-gan-ae")


def test_paper_code_group_is_the_rule_pairs_budget_and_batching():
    """``paper_code`` gives the rule-expert pairs their frames (null: train.frames, the paper's
    budget), the paper code's batching and target period; the corpus pairs keep the dqn group's."""
    p = repo_params({"train.frames": 1000})
    assert params.get(p, "paper_code.frames") is None
    assert {frames_of(p, pair) for pair in RULE_PAIRS} == {1000}
    p = repo_params({"train.frames": 1000, "paper_code.frames": 150_000})
    validate(p)
    assert {pair: frames_of(p, pair) for pair in RULE_PAIRS} == dict.fromkeys(RULE_PAIRS, 150_000)
    assert {pair: frames_of(p, pair) for pair in DQN_FAMILY} == dict.fromkeys(DQN_FAMILY, 1000)
    rule = config_for(p, registry.pair_from_name("wdqn-keep-rule-human"))
    corpus = config_for(p, registry.pair_from_name("wdqn-keep-human"))
    assert (rule.expert_source, rule.expert_batching, rule.target_update_every,
            rule.rule_episodes, rule.warm_start) == ("rule", "separate", 1000, 1000, "keep")
    assert (corpus.expert_source, corpus.expert_batching, corpus.target_update_every) == (
        "corpus", "mixed", 300)
    assert config_for(p, registry.pair_from_name("wdqn-rule-gan-ae")).warm_start == "remove"


@pytest.mark.parametrize("key, value, expected", [
    ("dqn.expert_source", "pickle", "dqn.expert_source"),
    ("dqn.expert_batching", "interleaved", "dqn.expert_batching"),
    ("dqn.rule_episodes", 0, "dqn.rule_episodes"),
    ("paper_code.frames", 0, "paper_code.frames"),
    ("paper_code.expert_source", "rule", "set by the agent name"),
])
def test_schema_checks_the_expert_memory_keys(key, value, expected):
    with pytest.raises(DpwaError) as info:
        validate(repo_params({key: value}))
    assert expected in str(info.value) and "\n" not in str(info.value)
