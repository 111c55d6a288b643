"""GAN reward learning: Gumbel straight-through, negative sources, learning, determinism, resume,
NaN guard, the frozen RewardModel and the Parquet pair reader."""

from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch

from dpwa_cli.errors import DpwaError
from dpwa_cli.reward.autoencoder import AutoencoderConfig, embed, train_autoencoder
from dpwa_cli.reward.data import domain_mask, load_pairs, load_states
from dpwa_cli.reward.gan import (
    Discriminator,
    GanConfig,
    Generator,
    HistoryBuffer,
    gumbel_softmax_st,
    negative_counts,
    roc_auc,
    swap_actions,
    train_reward,
)
from dpwa_cli.reward.model import RewardModel, score_split
from dpwa_cli.seeding import torch_generator as make_generator
from tests.fixtures.reward_data import N_ACTIONS, TINY, TRAIN, VAL, write_pairs_table

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def encoder():
    config = AutoencoderConfig(kind="ae", epochs=5, batch_size=32, hidden=32, latent=16, lr=3e-3)
    model, _ = train_autoencoder(TRAIN.states, VAL.states, config, progress=False)
    return model


def run(tmp, encoder, train=TRAIN, **changes):
    config = dataclasses.replace(TINY, **changes)
    return train_reward(train, VAL, encoder, config, tmp, n_actions=N_ACTIONS, progress=False)


# --------------------------------------------------------------------------- building blocks


def test_gumbel_straight_through_is_one_hot_with_soft_gradient():
    logits = torch.randn(64, 300, requires_grad=True)
    out = gumbel_softmax_st(logits, 0.8, make_generator(0))
    assert set(out.detach().unique().tolist()) <= {0.0, 1.0}
    assert torch.equal(out.detach().sum(dim=1), torch.ones(64))
    (out * torch.randn(64, 300, generator=make_generator(1))).sum().backward()
    assert logits.grad is not None and logits.grad.abs().sum() > 0


def test_gumbel_samples_follow_the_logits():
    logits = torch.tensor([[0.0, 3.0, -5.0]]).repeat(4000, 1)
    counts = gumbel_softmax_st(logits, 0.8, make_generator(0)).sum(dim=0)
    expected = torch.softmax(logits[0], dim=0) * 4000
    assert torch.allclose(counts, expected, atol=100)


def test_generator_shapes_and_one_hot_actions():
    gen = Generator(TINY, N_ACTIONS, 16)
    emb, act = gen(10, make_generator(0))
    assert emb.shape == (10, 16) and act.shape == (10, N_ACTIONS)
    assert torch.equal(act.detach().sum(dim=1), torch.ones(10))
    assert Discriminator(TINY, 16, N_ACTIONS)(emb, act).shape == (10,)


@pytest.mark.parametrize("n_actions", [2, 3, 300])
def test_swapped_actions_always_differ(n_actions):
    actions = torch.arange(n_actions).repeat(50)
    swapped = swap_actions(actions, n_actions, make_generator(0))
    assert (swapped != actions).all()
    assert swapped.min() >= 0 and swapped.max() < n_actions
    if n_actions <= 3:  # every other action is drawn
        assert len(set(zip(actions.tolist(), swapped.tolist(), strict=True))) == n_actions * (
            n_actions - 1)


def test_history_buffer_caps_and_replaces_randomly():
    buf = HistoryBuffer(capacity=10, latent=2)
    g = make_generator(0)
    buf.push(torch.zeros(6, 2), torch.zeros(6, dtype=torch.int64), g)
    assert len(buf) == 6
    buf.push(torch.ones(6, 2), torch.ones(6, dtype=torch.int64), g)
    assert len(buf) == 10 and buf.act.tolist().count(1) >= 4  # filled first, then replaced
    for step in range(2, 30):
        buf.push(torch.full((3, 2), float(step)), torch.full((3,), step), g)
    assert len(buf) == 10
    assert len(set(buf.act.tolist())) > 3  # replacement is random, not a FIFO of the last 10
    assert torch.equal(buf.emb[:, 0].long(), buf.act)  # pairs stay together
    emb, act = buf.sample(50, g)
    assert emb.shape == (50, 2) and torch.equal(emb[:, 0].long(), act)


def test_history_buffer_later_pair_wins_a_slot_drawn_twice():
    buf = HistoryBuffer(capacity=1, latent=1)
    g = make_generator(0)
    buf.push(torch.zeros(1, 1), torch.zeros(1, dtype=torch.int64), g)
    buf.push(torch.arange(1.0, 6.0)[:, None], torch.arange(1, 6), g)
    assert buf.act.tolist() == [5]


def test_negative_counts():
    assert negative_counts(64, (0.25, 0.5, 0.25), True) == (16, 32, 16)
    assert negative_counts(64, (0.25, 0.5, 0.25), False) == (32, 32, 0)
    assert sum(negative_counts(33, (1, 1, 1), True)) == 33


def test_roc_auc_with_ranks():
    assert roc_auc(np.array([3.0, 4.0]), np.array([1.0, 2.0])) == 1.0
    assert roc_auc(np.array([1.0]), np.array([2.0])) == 0.0
    assert roc_auc(np.ones(5), np.ones(7)) == 0.5
    rng = np.random.default_rng(0)
    pos, neg = rng.integers(0, 5, 40).astype(float), rng.integers(0, 5, 30).astype(float)
    brute = np.mean([(p > q) + 0.5 * (p == q) for p in pos for q in neg])
    assert roc_auc(pos, neg) == pytest.approx(brute)


# --------------------------------------------------------------------------- training


@pytest.mark.slow
def test_learns_state_dependent_actions(tmp_path, encoder):
    metrics = run(tmp_path, encoder, epochs=8, dropout=0.0)
    assert metrics["auc_val"] > 0.8
    assert metrics["d_real_val"] > metrics["d_swapped_val"]
    curve = (tmp_path / "curve.tsv").read_text().splitlines()
    assert curve[0].split("\t") == ["epoch", "d_real_val", "d_fake_val", "d_swapped_val",
                                    "g_loss", "d_loss", "auc_val"]
    assert len(curve) == 1 + 8


@pytest.mark.slow
def test_deterministic_and_leaves_global_rng_alone(tmp_path, encoder):
    state = torch.random.get_rng_state()
    a = run(tmp_path / "a", encoder)
    b = run(tmp_path / "b", encoder)
    assert a == b
    assert torch.equal(state, torch.random.get_rng_state())
    assert (tmp_path / "a/curve.tsv").read_text() == (tmp_path / "b/curve.tsv").read_text()


def _state(path):
    return torch.load(path / "model.pt", weights_only=True)["discriminator"]


@pytest.mark.slow
def test_resume_gives_the_uninterrupted_result(tmp_path, encoder):
    whole = run(tmp_path / "whole", encoder, epochs=3)
    run(tmp_path / "parts", encoder, epochs=1)  # "interrupted" after one epoch
    resumed = run(tmp_path / "parts", encoder, epochs=3)
    assert resumed == whole
    for k, v in _state(tmp_path / "whole").items():
        assert torch.equal(v, _state(tmp_path / "parts")[k]), k
    assert (tmp_path / "whole/curve.tsv").read_text() == (tmp_path / "parts/curve.tsv").read_text()


def test_checkpoint_from_other_settings_is_ignored(tmp_path, encoder):
    run(tmp_path / "x", encoder, epochs=1, lr=1e-3)
    fresh = run(tmp_path / "y", encoder, epochs=1)
    again = run(tmp_path / "x", encoder, epochs=1)  # lr differs from the checkpoint's
    assert again == fresh


def test_nan_guard_names_the_epoch(tmp_path, encoder):
    with pytest.raises(DpwaError, match="epoch 1"):
        run(tmp_path, encoder, lr=1e30, epochs=1)


def test_factored_wgan_paper_loss_and_domain_split(tmp_path, encoder):
    matrix = np.array([[1, 0, 1], [0, 1, 1], [1, 1, 0], [1, 0, 0],
                       [0, 1, 0], [0, 0, 1], [1, 1, 1], [0, 0, 0]], np.uint8)
    config = dataclasses.replace(TINY, epochs=1, action_repr="factored", wgan=True,
                                 g_loss="paper", optimizer="rmsprop",
                                 exclude_domains=("hotel",), report_domains=("hotel",))
    metrics = train_reward(TRAIN, VAL, encoder, config, tmp_path, action_matrix=matrix,
                           progress=False)
    n_hotel = int(domain_mask(TRAIN.domains, ["hotel"]).sum())
    assert metrics["n_train"] == len(TRAIN) - n_hotel and metrics["n_train_excluded"] == n_hotel
    assert metrics["n_val_hotel"] == int(domain_mask(VAL.domains, ["hotel"]).sum())
    assert 0 <= metrics["auc_val_hotel"] <= 1
    model = RewardModel.load(tmp_path / "model.pt")
    assert np.array_equal(model.action_matrix, matrix)
    d = model.d(VAL.states, VAL.actions)
    assert ((d > 0) & (d < 1)).all()


def test_bad_inputs(tmp_path, encoder):
    with pytest.raises(DpwaError, match="outside"):
        train_reward(TRAIN, VAL, encoder, TINY, tmp_path, n_actions=4, progress=False)
    with pytest.raises(DpwaError, match="factored"):
        train_reward(TRAIN, VAL, encoder, dataclasses.replace(TINY, action_repr="factored"),
                     tmp_path, n_actions=N_ACTIONS, progress=False)
    with pytest.raises(DpwaError, match="reward.bogus"):
        GanConfig.from_dict({"bogus": 1})
    with pytest.raises(DpwaError, match="reward.tau"):
        GanConfig(tau=0)
    assert GanConfig.from_dict({"lr": "5e-4", "exclude_domains": ["hotel"]}).exclude_domains == (
        "hotel",)


# --------------------------------------------------------------------------- frozen model


def test_reward_model_matches_the_trained_discriminator(tmp_path, encoder):
    run(tmp_path, encoder, epochs=1)
    payload = torch.load(tmp_path / "model.pt", weights_only=True)
    disc = Discriminator(TINY, 16, N_ACTIONS)
    disc.load_state_dict(payload["discriminator"])
    disc.eval()
    with torch.no_grad():
        onehot = torch.eye(N_ACTIONS)[torch.from_numpy(VAL.actions)]
        expected = torch.sigmoid(disc(embed(encoder, VAL.states), onehot)).numpy()

    model = RewardModel.load(tmp_path / "model.pt")
    d = model.d(VAL.states, VAL.actions)
    assert d.dtype == np.float32 and d.shape == (len(VAL),)
    np.testing.assert_allclose(d, expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(model.log_d(VAL.states, VAL.actions), np.log(d), rtol=1e-5)
    one = model.d(VAL.states[3:4], VAL.actions[3:4])
    assert one.shape == (1,) and one[0] == pytest.approx(d[3], rel=1e-5)
    assert model.metrics["auc_val"] == payload["metrics"]["auc_val"]

    scores = score_split(model, VAL.states, VAL.actions, seed=0)
    assert scores == score_split(model, VAL.states, VAL.actions, seed=0)
    assert set(scores) >= {"mean_d_human", "mean_d_swapped", "mean_d_generated"}
    assert scores["mean_d_human"] == pytest.approx(float(d.mean()), rel=1e-6)


def test_log_d_is_clamped(tmp_path, encoder):
    run(tmp_path, encoder, epochs=1)
    model = RewardModel.load(tmp_path / "model.pt")
    model._b3 = model._b3 + 1e4  # force D -> 1
    assert (model.log_d(VAL.states[:4], VAL.actions[:4]) == np.log(np.float32(1 - 1e-7))).all()
    model._b3 = model._b3 - 2e4  # force D -> 0
    assert np.allclose(model.log_d(VAL.states[:4], VAL.actions[:4]), np.log(1e-7))


def test_reward_model_load_errors(tmp_path):
    with pytest.raises(DpwaError, match="not found"):
        RewardModel.load(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"garbage")
    with pytest.raises(DpwaError, match="bad.pt"):
        RewardModel.load(bad)
    partial = tmp_path / "partial.pt"
    torch.save({"format": "dpwa-reward/1", "config": {}}, partial)
    with pytest.raises(DpwaError, match="partial.pt: corrupt"):
        RewardModel.load(partial)


# --------------------------------------------------------------------------- Parquet reader


def test_load_pairs(tmp_path):
    bits = np.eye(392, dtype=np.uint8)
    rows = [{"id": "a", "domains": ["hotel", "taxi"], "state": bits[0], "action": 5},
            {"id": "b", "domains": ["train"], "state": bits[1], "action": 7},
            {"id": "c", "domains": [], "state": bits[2], "action": 0}]
    write_pairs_table(tmp_path / "t.parquet", rows)
    states, actions, domains = load_pairs(tmp_path / "t.parquet")
    assert states.shape == (3, 392) and states.dtype == np.uint8
    assert np.array_equal(states, bits[:3]) and actions.tolist() == [5, 7, 0]
    assert actions.dtype == np.int64 and domains == (("hotel", "taxi"), ("train",), ())
    states, actions, domains = load_pairs(tmp_path / "t.parquet", exclude_domains=["hotel"])
    assert actions.tolist() == [7, 0] and np.array_equal(states, bits[1:3])
    assert np.array_equal(load_states(tmp_path / "t.parquet"), bits[:3])
    with pytest.raises(DpwaError, match="not found"):
        load_pairs(tmp_path / "missing.parquet")
    pq.write_table(pa.table({"state": [1, 2]}), tmp_path / "bad.parquet")
    with pytest.raises(DpwaError, match="bad.parquet"):
        load_pairs(tmp_path / "bad.parquet")


# --------------------------------------------------------------------------- stages


ATOMS = ["Hotel-Inform-Area", "Hotel-Request-Area", "Train-Inform-Day", "Train-Request-Day",
         "Taxi-Inform-Car", "general-bye-none", "general-thank-none", "Hotel-Inform-Stars"]


def test_stages_smoke(tmp_path):
    import json

    import yaml

    from dpwa_cli.multiwoz.actions import ActionVocab
    from dpwa_cli.pipeline import autoencoder as ae_stage
    from dpwa_cli.pipeline import reward as reward_stage

    for split, pairs in (("train", TRAIN), ("val", VAL)):
        rows = [{"id": f"d{i // 4}", "domains": list(d), "state": s, "action": int(a)}
                for i, (s, a, d) in enumerate(zip(pairs.states, pairs.actions, pairs.domains,
                                                  strict=True))]
        write_pairs_table(tmp_path / f"{split}.parquet", rows)
    (tmp_path / "actions.json").write_text(json.dumps(ActionVocab([[a] for a in ATOMS]).to_json()))
    small = {k: v for k, v in dataclasses.asdict(TINY).items()
             if k not in ("seed", "exclude_domains", "report_domains", "action_repr")}
    p = {"base": {"seed": 3},
         "autoencoder": {"hidden": 16, "latent": 8, "epochs": 1, "batch_size": 64},
         "reward": {**small, "epochs": 1}}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(p))
    ae = ae_stage.run(p, "ae", tmp_path / "train.parquet", tmp_path / "val.parquet",
                      tmp_path / "ae.pt", tmp_path / "ae.json", progress=False)
    assert json.loads((tmp_path / "ae.json").read_text())["kind"] == "ae" == ae["kind"]
    out = tmp_path / "gan-ae-nohotel"
    result = reward_stage.run(p, "gan-ae-nohotel", tmp_path / "train.parquet",
                              tmp_path / "val.parquet", tmp_path / "actions.json",
                              tmp_path / "ae.pt", out, tmp_path / "m.json", tmp_path / "c.tsv",
                              progress=False)
    assert result["action_repr"] == "factored" and result["n_train_excluded"] > 0
    assert "auc_val_hotel" in json.loads((tmp_path / "m.json").read_text())
    assert (out / "model.pt").is_file() and (out / "checkpoint.pt").is_file()
    assert RewardModel.load(out / "model.pt").config.seed == 3
    with pytest.raises(DpwaError, match="needs vae"):
        reward_stage.run(p, "gan-vae-full", tmp_path / "train.parquet", tmp_path / "val.parquet",
                         tmp_path / "actions.json", tmp_path / "ae.pt", out, tmp_path / "m.json",
                         tmp_path / "c.tsv", progress=False)
    with pytest.raises(DpwaError, match="reward.action_repr"):
        reward_stage.config_from_params({**p, "reward": {"action_repr": "onehot"}}, "gan-ae-full")


@pytest.mark.slow
def test_transfer_score_part_separates_a_held_out_domain(tmp_path, encoder):
    """Hotel rows act with actions 0-3, the others with 4-7: a model trained without the hotel
    rows never saw 0-3 as human, scores the hotel rows' human actions far worse than a model
    trained on everything, and favours the other domain's actions on their states."""
    from dpwa_cli.reward.data import Pairs, domain_mask
    from dpwa_cli.reward.transfer import entry_domain, score_part

    assert entry_domain(("Hotel-Inform-Area", "Hotel-Request-Ref")) == "hotel"
    assert entry_domain(()) == "none"

    def split_actions(pairs):
        hotel = domain_mask(pairs.domains, ["hotel"])
        actions = pairs.states[:, :2].astype(np.int64) @ np.array([1, 2]) + np.where(hotel, 0, 4)
        return Pairs(pairs.states, actions, pairs.domains), hotel

    train, train_hotel = split_actions(TRAIN)
    val, val_hotel = split_actions(VAL)
    without = Pairs(train.states[~train_hotel], train.actions[~train_hotel],
                    tuple(d for d, h in zip(train.domains, train_hotel, strict=True) if not h))
    names = ["hotel"] * 4 + ["train"] * 4
    parts = {}
    for label, data in (("all", train), ("without", without)):
        run(tmp_path / label, encoder, train=data, epochs=8, dropout=0.0)
        model = RewardModel.load(tmp_path / label / "model.pt")
        args = (model, names, val.states[val_hotel], val.actions[val_hotel])
        parts[label] = score_part(*args, np.random.default_rng(0), max_states=50)
        assert score_part(*args, np.random.default_rng(0), max_states=50) == parts[label]
        assert parts[label]["pairs"] == int(val_hotel.sum())
        assert sum(parts[label]["favourite_domain_share"].values()) == pytest.approx(1.0)
        assert parts[label]["human_domain_share"] == {"hotel": 1.0}
    assert parts["without"]["mean_log_d_human"] < parts["all"]["mean_log_d_human"] - 1.0
    assert parts["all"]["auc_human_vs_swapped"] > parts["without"]["auc_human_vs_swapped"]
    assert parts["without"]["favourite_domain_share"].get("train", 0) > 0.5
    with pytest.raises(DpwaError, match="action domains"):
        score_part(model, names[:3], VAL.states, VAL.actions, np.random.default_rng(0))

    # the transfer stage's function: the same scores per model, from files, written as metrics
    import json

    from dpwa_cli.multiwoz.actions import ActionVocab
    from dpwa_cli.pipeline import transfer

    atoms = [f"Hotel-Inform-A{i}" for i in range(4)] + [f"Train-Inform-A{i}" for i in range(4)]
    (tmp_path / "actions.json").write_text(json.dumps(ActionVocab([[a] for a in atoms]).to_json()))
    rows = [{"id": f"d{i}", "domains": list(d), "state": st, "action": int(a)}
            for i, (st, a, d) in enumerate(zip(val.states, val.actions, val.domains, strict=True))]
    write_pairs_table(tmp_path / "val.parquet", rows)
    models = {label: tmp_path / label / "model.pt" for label in ("all", "without")}
    result = transfer.run(tmp_path / "actions.json", tmp_path / "val.parquet", models, "hotel",
                          0, tmp_path / "transfer.json")
    assert json.loads((tmp_path / "transfer.json").read_text())["models"].keys() == models.keys()
    got = result["models"]["without"]["held_out"]
    assert got["pairs"] == int(val_hotel.sum()) and got["human_domain_share"] == {"hotel": 1.0}
    assert got["mean_log_d_human"] < result["models"]["all"]["held_out"]["mean_log_d_human"] - 1
    assert result["models"]["without"]["other"]["pairs"] == int((~val_hotel).sum())
    write_pairs_table(tmp_path / "no_hotel.parquet", [r for r in rows if "hotel" not in r["domains"]])
    with pytest.raises(DpwaError, match="with and without hotel"):
        transfer.run(tmp_path / "actions.json", tmp_path / "no_hotel.parquet", models, "hotel", 0,
                     tmp_path / "never.json")
    assert not (tmp_path / "never.json").exists()
