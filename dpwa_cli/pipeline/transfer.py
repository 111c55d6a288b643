"""The transfer stage's logic: how the transfer study's reward models score the held-out
domain's human pairs (paper §5.3), to say why a reward that never saw a domain helps or hurts it.

Each model is scored on the held-out table's human pairs twice: on dialogues whose goal touches
the held-out domain, and on the rest (:func:`dpwa_cli.reward.transfer.score_part`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from dpwa_cli import metrics
from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.actions import load_vocab
from dpwa_cli.reward.data import domain_mask, load_pairs
from dpwa_cli.reward.model import RewardModel
from dpwa_cli.reward.transfer import entry_domain, score_part


def diagnose(vocab_path: Path, table_path: Path, reward_models: Mapping[str, Path],
             held_out: str, seed: int) -> dict:
    """``{"held_out", "table", "models": {name: {"held_out": ..., "other": ...}}}``; every
    model draws its swapped actions and scored states from its own generator seeded ``seed``."""
    vocab = load_vocab(vocab_path)
    action_domains = [entry_domain(e) for e in vocab.entries]
    states, actions, domains = load_pairs(table_path)
    inside = domain_mask(domains, [held_out])
    if not inside.any() or inside.all():
        raise DpwaError(f"{table_path}: needs dialogues with and without {held_out} goals")
    scores: dict = {}
    for name, path in reward_models.items():
        model = RewardModel.load(path)
        rng = np.random.default_rng(seed)
        scores[name] = {part: score_part(model, action_domains, states[m], actions[m], rng)
                        for part, m in (("held_out", inside), ("other", ~inside))}
    return {"held_out": held_out, "table": Path(table_path).name, "seed": seed,
            "models": scores}


def run(vocab_path: Path, table_path: Path, reward_models: Mapping[str, Path], held_out: str,
        seed: int, out: Path) -> dict:
    """:func:`diagnose`, written to ``out``."""
    result = diagnose(vocab_path, table_path, reward_models, held_out, seed)
    metrics.write(out, result)
    return result
