"""Stage `autoencoder@<kind>`: train the state VAE (or plain AE) the reward GAN embeds states with."""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from dpwa_cli import metrics, params
from dpwa_cli.errors import DpwaError, exit_on_error
from dpwa_cli.reward.autoencoder import KINDS, AutoencoderConfig, train_autoencoder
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


@exit_on_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--kind", choices=KINDS, required=True)
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument("--train", type=Path, default=Path("data/processed/train.parquet"))
    parser.add_argument("--val", type=Path, default=Path("data/processed/val.parquet"))
    parser.add_argument("--out", type=Path, default=None,
                        help="model file (default models/autoencoder/<kind>.pt)")
    parser.add_argument("--metrics", type=Path, default=None,
                        help="metrics file (default metrics/autoencoder/<kind>.json)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch CPU threads (tiny networks: 1 is fastest, and steady on a "
                             "shared machine)")
    args = parser.parse_args()
    torch.set_num_threads(max(1, args.threads))
    out = args.out or Path(f"models/autoencoder/{args.kind}.pt")
    metrics_path = args.metrics or Path(f"metrics/autoencoder/{args.kind}.json")
    result = run(params.load(args.params), args.kind, args.train, args.val, out, metrics_path,
                 progress=not args.no_progress)
    print(f"{args.kind}: val bit accuracy {result['val_bit_accuracy']:.4f}, "
          f"exact {result['val_exact_share']:.3f} -> {out}")


if __name__ == "__main__":
    main()
