"""Why does the no-Hotel reward hurt Hotel goals? (issue #12, paper §5.3 transfer)

Scores the reward models of one project on the held-out table's human pairs, split into
dialogues whose goal touches Hotel and the rest. For each model and part it gives:
- mean log D of the human action and of a random other action (the swapped negatives);
- the AUC between the two;
- which domain D's favourite action belongs to on those states (argmax over the vocabulary).

Comparing `gan-vae-nohotel` with `gan-vae-fullfactored` separates two causes. Both read
factored actions with the same VAE encoder, which was trained on every domain. So a gap between
them comes from the Hotel dialogues the no-Hotel discriminator never saw, not from the factored
action form or the encoder. The gap to `gan-vae-full` (one-hot actions) is the representation's
share.

    PYTHONPATH=. python benchmarks/transfer_diagnosis.py --project /path/to/project [--json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from dpwa_cli.layout import Layout
from dpwa_cli.multiwoz.actions import load_vocab
from dpwa_cli.reward.data import domain_mask, load_pairs
from dpwa_cli.reward.model import RewardModel
from dpwa_cli.reward.transfer import entry_domain, score_part

MODELS = ("gan-vae-full", "gan-vae-fullfactored", "gan-vae-nohotel")
HELD_OUT = "hotel"


def diagnose(layout: Layout, split: str = "val", seed: int = 0) -> dict:
    """Per reward model of the project, per part (hotel / other): :func:`score_part`."""
    vocab = load_vocab(layout.vocab)
    action_domains = [entry_domain(e) for e in vocab.entries]
    states, actions, domains = load_pairs(layout.vocab_table(split))
    hotel = domain_mask(domains, [HELD_OUT])
    out: dict = {}
    for name in MODELS:
        if layout.reward_model(name).exists():
            model = RewardModel.load(layout.reward_model(name))
            rng = np.random.default_rng(seed)
            out[name] = {part: score_part(model, action_domains, states[m], actions[m], rng)
                         for part, m in (("hotel", hotel), ("other", ~hotel))}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--project", type=Path, default=Path("."))
    parser.add_argument("--split", default="val")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = diagnose(Layout(args.project), args.split, args.seed)
    if args.json:
        print(json.dumps(result, indent=2, sort_keys=True))
        return
    print("| reward model | goals | pairs | log D human | log D swapped | AUC | D's favourite "
          "action's domain | human action's domain |")
    print("|---|---|---|---|---|---|---|---|")
    for name, parts in result.items():
        for part, r in parts.items():
            fav = ", ".join(f"{d} {v:.2f}" for d, v in r["favourite_domain_share"].items())
            hum = ", ".join(f"{d} {v:.2f}" for d, v in r["human_domain_share"].items())
            print(f"| {name} | {part} | {r['pairs']} | {r['mean_log_d_human']:.2f} | "
                  f"{r['mean_log_d_swapped']:.2f} | {r['auc_human_vs_swapped']:.3f} | {fav} | "
                  f"{hum} |")


if __name__ == "__main__":
    main()
