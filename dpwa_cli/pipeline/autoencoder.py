"""Stage `autoencoder@<kind>`: train the state VAE (or plain AE) the reward GAN embeds states with."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli import metrics, params
from dpwa_cli.errors import DpwaError
from dpwa_cli.reward.autoencoder import AutoencoderConfig, train_autoencoder
from dpwa_cli.reward.data import load_states


def config_from_params(p: dict, kind: str) -> AutoencoderConfig:
    """``autoencoder`` group + ``base.seed``; the kind comes from the command line."""
    group = dict(params.get(p, "autoencoder", kind=dict))
    for key in ("kind", "seed"):
        if key in group:
            raise DpwaError(f"params.yaml: autoencoder.{key}: set by --kind / base.seed, remove it")
    seed = params.get(p, "base.seed", kind=int)
    return AutoencoderConfig.from_dict({**group, "kind": kind, "seed": seed})


def run(p: dict, kind: str, train_path: Path, val_path: Path, out: Path, metrics_path: Path,
        progress: bool = True) -> dict:
    """Train on the training states, save ``out``, write and return the val metrics."""
    config = config_from_params(p, kind)
    train_states = load_states(train_path)
    val_states = load_states(val_path)
    _, result = train_autoencoder(train_states, val_states, config, out, progress=progress)
    metrics.write(metrics_path, result)
    return result
