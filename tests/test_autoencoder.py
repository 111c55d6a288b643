"""State VAE / AE: shapes, learning on a tiny fixture, determinism, save/load, config errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dpwa_cli.errors import DpwaError
from dpwa_cli.reward.autoencoder import (
    Autoencoder,
    AutoencoderConfig,
    embed,
    evaluate,
    load_autoencoder,
    train_autoencoder,
)
from dpwa_cli.seeding import torch_generator as make_generator

pytestmark = pytest.mark.usefixtures("one_thread")


def patterns(n: int, seed: int) -> np.ndarray:
    """``n`` states drawn from 8 fixed sparse 392-bit patterns."""
    base = np.zeros((8, 392), np.uint8)
    rng = np.random.default_rng(123)
    for i in range(8):
        base[i, rng.choice(392, size=6, replace=False)] = 1
    return base[np.random.default_rng(seed).integers(0, 8, size=n)]


SMALL = {"hidden": 32, "latent": 8, "lr": 1e-2, "batch_size": 32}


@pytest.mark.parametrize("kind", ["vae", "ae"])
def test_shapes(kind):
    model = Autoencoder(AutoencoderConfig(kind=kind))
    x = torch.from_numpy(patterns(5, 0).astype(np.float32))
    logits, mu, logvar = model(x, make_generator(0))
    assert logits.shape == (5, 392) and mu.shape == (5, 64)
    assert (logvar is None) == (kind == "ae")
    assert torch.equal(model.encode(x), mu)
    assert embed(model, patterns(5, 0)).shape == (5, 64)


@pytest.mark.parametrize("kind", ["vae", "ae"])
def test_learns_patterns_and_round_trips(kind, tmp_path):
    train, val = patterns(256, 0), patterns(64, 1)
    config = AutoencoderConfig(kind=kind, epochs=25, **SMALL)
    before = evaluate(Autoencoder(config), val)["recon_bce"]
    model, metrics = train_autoencoder(train, val, config, tmp_path / f"{kind}.pt",
                                       progress=False)
    assert metrics["val_recon_bce"] < before / 4
    assert metrics["val_bit_accuracy"] > 0.99
    assert metrics["val_exact_share"] > 0.9
    loaded = load_autoencoder(tmp_path / f"{kind}.pt")
    assert loaded.kind == kind and loaded.config == config
    assert torch.equal(embed(loaded, val), embed(model, val))


def test_deterministic():
    train, val = patterns(96, 0), patterns(32, 1)
    config = AutoencoderConfig(kind="vae", epochs=2, **SMALL)
    m1, r1 = train_autoencoder(train, val, config, progress=False)
    m2, r2 = train_autoencoder(train, val, config, progress=False)
    assert r1 == r2
    for (k, v), v2 in zip(m1.state_dict().items(), m2.state_dict().values(), strict=True):
        assert torch.equal(v, v2), k


def test_does_not_touch_global_rng():
    state = torch.random.get_rng_state()
    train_autoencoder(patterns(32, 0), patterns(8, 1), AutoencoderConfig(epochs=1, **SMALL),
                      progress=False)
    assert torch.equal(state, torch.random.get_rng_state())


def test_load_errors(tmp_path):
    with pytest.raises(DpwaError, match="not found"):
        load_autoencoder(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(DpwaError, match="bad.pt"):
        load_autoencoder(bad)
    other = tmp_path / "other.pt"
    torch.save({"format": "something else"}, other)
    with pytest.raises(DpwaError, match="other.pt"):
        load_autoencoder(other)


def test_config_errors():
    with pytest.raises(DpwaError, match="autoencoder.kind"):
        AutoencoderConfig(kind="gan")
    with pytest.raises(DpwaError, match="autoencoder.bogus"):
        AutoencoderConfig.from_dict({"bogus": 1})
    with pytest.raises(DpwaError, match="autoencoder.epochs"):
        AutoencoderConfig(epochs=0)
    assert AutoencoderConfig.from_dict({"lr": "1e-3"}).lr == 1e-3  # YAML 1.1 reads 1e-3 as str
