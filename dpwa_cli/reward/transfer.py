"""How a reward model scores the pairs of one part of a table (the transfer study, paper §5.3).

A reward model trained without one domain can still have to score that domain's states and
actions. :func:`score_part` says how it does on a set of human pairs:
- log D of the human action and of a random other action, and the AUC between the two;
- which domain its favourite action belongs to (argmax of D over the whole vocabulary).

The transfer stage (:mod:`dpwa_cli.pipeline.transfer`) compares the no-Hotel model with the
all-domain ones this way.
"""

from __future__ import annotations

import collections
from collections.abc import Sequence

import numpy as np

from dpwa_cli.errors import DpwaError
from dpwa_cli.reward.gan import roc_auc
from dpwa_cli.reward.model import LOG_CLAMP, RewardModel


def entry_domain(entry: Sequence[str]) -> str:
    """The domain of a vocabulary entry's first atom (``Hotel-Inform-Area`` -> ``hotel``)."""
    return str(entry[0]).split("-")[0].lower() if entry else "none"


def _shares(values: np.ndarray, top: int) -> dict[str, float]:
    counts = collections.Counter(values.tolist())
    return {d: round(c / len(values), 3) for d, c in counts.most_common(top)}


def score_part(model: RewardModel, action_domains: Sequence[str], states: np.ndarray,
               actions: np.ndarray, rng: np.random.Generator, max_states: int = 2000,
               top: int = 4) -> dict:
    """The scores of the module doc on the human pairs (``states``, ``actions``);
    ``action_domains[i]`` is action i's domain, the favourite action is taken on at most
    ``max_states`` of the states."""
    domains = np.asarray(action_domains)
    n_actions = len(domains)
    if len(actions) == 0:
        raise DpwaError("transfer diagnosis: no pairs in this part")
    if n_actions != model.n_actions:
        raise DpwaError(f"transfer diagnosis: {n_actions} action domains for a model of "
                        f"{model.n_actions} actions")
    swapped = (actions + rng.integers(1, n_actions, size=len(actions))) % n_actions
    d_human, d_swapped = model.d(states, actions), model.d(states, swapped)
    pick = rng.choice(len(states), size=min(max_states, len(states)), replace=False)
    emb = model.embed(states[pick])
    scores = np.stack([model.d_embedded(emb, np.full(len(pick), i, np.int64))
                       for i in range(n_actions)], axis=1)
    return {
        "pairs": int(len(actions)),
        "mean_log_d_human": float(np.log(np.clip(d_human, *LOG_CLAMP)).mean()),
        "mean_log_d_swapped": float(np.log(np.clip(d_swapped, *LOG_CLAMP)).mean()),
        "auc_human_vs_swapped": float(roc_auc(d_human, d_swapped)),
        "favourite_domain_share": _shares(domains[scores.argmax(axis=1)], top),
        "human_domain_share": _shares(domains[actions[pick]], top),
    }
