"""GAIL and AIRL: the adversarial baselines' reward models, trained during PPO (Li et al. §4.4).

Both discriminate human transitions (label 1) from the policy's (label 0) with a logistic loss on a
logit, and both are pre-trainable against the warm-start policy's own actions on human states
(:func:`pretrain_discriminator`).

* GAIL: logit = MLP(state ⊕ onehot(action)), 692 -> 100 ReLU -> 1 (REFERENCE §6.4 sizes; Adam
  5e-4, β (0.5, 0.999), grad-norm clip 3). Reward log D (default; always negative, so it does not
  pay the agent for long dialogues) or D (``gail_reward="d"``, the reference's choice).
* AIRL: f(s, a, s') = g(s, a) + γ(1 − done) h(s') − h(s), g: 692 -> 64 -> 1, h: 392 -> 64 -> 1;
  logit = f − log π(a|s) (Fu et al.'s discriminator), reward = f − log π(a|s). This is the
  standard AIRL loss; the reference's disabled code used a WGAN-style loss with weight clipping.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from dpwa_cli.agents.buffers import HumanData
from dpwa_cli.agents.networks import configure_torch, mlp, policy_net
from dpwa_cli.errors import DpwaError

if TYPE_CHECKING:
    from dpwa_cli.agents.ppo import PPOConfig

KINDS = ("gail", "airl")


class Transitions(NamedTuple):
    """A batch of transitions as tensors; ``logp`` = log π(a|s) under the current policy."""

    states: torch.Tensor  # (B, 392) float
    actions: torch.Tensor  # (B,) long
    next_states: torch.Tensor  # (B, 392) float
    dones: torch.Tensor  # (B,) float
    logp: torch.Tensor  # (B,) float


def _state_action(states: torch.Tensor, actions: torch.Tensor, n_actions: int) -> torch.Tensor:
    return torch.cat([states, F.one_hot(actions, n_actions).to(states.dtype)], dim=1)


class GailDiscriminator(nn.Module):
    def __init__(self, dims: tuple[int, int], hidden: int, generator: torch.Generator):
        super().__init__()
        self.n_actions = dims[1]
        self.net = mlp([sum(dims), hidden, 1], generator)

    def logits(self, b: Transitions) -> torch.Tensor:
        return self.net(_state_action(b.states, b.actions, self.n_actions)).squeeze(1)


class AirlDiscriminator(nn.Module):
    def __init__(self, dims: tuple[int, int], hidden: int, gamma: float,
                 generator: torch.Generator):
        super().__init__()
        self.n_actions, self.gamma = dims[1], gamma
        self.g = mlp([sum(dims), hidden, 1], generator)  # reward term g(s, a)
        self.h = mlp([dims[0], hidden, 1], generator)  # shaping term h(s)

    def f(self, b: Transitions) -> torch.Tensor:
        g = self.g(_state_action(b.states, b.actions, self.n_actions)).squeeze(1)
        h, h_next = self.h(b.states).squeeze(1), self.h(b.next_states).squeeze(1)
        return g + self.gamma * (1.0 - b.dones) * h_next - h

    def logits(self, b: Transitions) -> torch.Tensor:
        return self.f(b) - b.logp


class Adversary:
    """A GAIL or AIRL discriminator with its optimiser."""

    def __init__(self, kind: str, c: PPOConfig, dims: tuple[int, int],
                 generator: torch.Generator):
        if kind not in KINDS:
            raise DpwaError(f"adversary kind {kind!r}: expected one of {KINDS}")
        self.kind, self.c = kind, c
        self.net = (GailDiscriminator(dims, c.disc_hidden, generator) if kind == "gail"
                    else AirlDiscriminator(dims, c.airl_hidden, c.gamma, generator))
        self.opt = torch.optim.Adam(self.net.parameters(), lr=c.disc_lr, betas=(0.5, 0.999))

    def update(self, real: Transitions, fake: Transitions) -> float:
        """One logistic-loss step: human transitions -> 1, policy transitions -> 0."""
        lr, lf = self.net.logits(real), self.net.logits(fake)
        loss = (F.binary_cross_entropy_with_logits(lr, torch.ones_like(lr))
                + F.binary_cross_entropy_with_logits(lf, torch.zeros_like(lf)))
        self.opt.zero_grad()
        loss.backward()
        if self.c.disc_grad_clip > 0:
            nn.utils.clip_grad_norm_(self.net.parameters(), self.c.disc_grad_clip)
        self.opt.step()
        return float(loss.detach())

    @torch.no_grad()
    def reward(self, b: Transitions) -> np.ndarray:
        if self.kind == "airl":
            return (self.net.f(b) - b.logp).numpy()
        logits = self.net.logits(b)
        d = F.logsigmoid(logits) if self.c.gail_reward == "log_d" else torch.sigmoid(logits)
        return d.numpy()

    @torch.no_grad()
    def d(self, b: Transitions) -> float:
        """Mean D = sigmoid(logit) over a batch (a diagnostic: ~1 on human data, ~0 on the policy's)."""
        return float(torch.sigmoid(self.net.logits(b)).mean())

    def state_dict(self) -> dict:
        return {"net": self.net.state_dict(), "opt": self.opt.state_dict()}

    def load_state_dict(self, d: Mapping) -> None:
        self.net.load_state_dict(d["net"])
        self.opt.load_state_dict(d["opt"])

    def load_net(self, state_dict: Mapping, source: str) -> None:
        try:
            self.net.load_state_dict(state_dict)
        except (RuntimeError, KeyError) as err:
            raise DpwaError(f"{source}: not a {self.kind} discriminator ({err})") from None


def human_batch(human: HumanData, idx: np.ndarray, actor: nn.Module) -> Transitions:
    """Human transitions ``idx`` with log π(a|s) under ``actor``."""
    s = torch.from_numpy(human.states[idx]).float()
    a = torch.from_numpy(human.actions[idx])
    with torch.no_grad():
        logp = torch.log_softmax(actor(s), dim=1).gather(1, a[:, None]).squeeze(1)
    return Transitions(s, a, torch.from_numpy(human.next_states[idx]).float(),
                       torch.from_numpy(human.dones[idx].astype(np.float32)), logp)


def policy_on_human_states(human: HumanData, idx: np.ndarray, actor: nn.Module,
                           rng: np.random.Generator) -> Transitions:
    """Human states ``idx`` with actions sampled from ``actor`` (and the human next states)."""
    s = torch.from_numpy(human.states[idx]).float()
    with torch.no_grad():
        logp_all = torch.log_softmax(actor(s), dim=1)
    a = torch.from_numpy(sample_actions(logp_all.exp().numpy(), rng))
    return Transitions(s, a, torch.from_numpy(human.next_states[idx]).float(),
                       torch.from_numpy(human.dones[idx].astype(np.float32)),
                       logp_all.gather(1, a[:, None]).squeeze(1))


def sample_actions(probs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One categorical draw per row of ``probs`` (B, A), by inverse CDF with ``rng``."""
    cdf = np.cumsum(probs, axis=1)
    u = rng.random(len(probs)) * cdf[:, -1]
    return np.minimum((cdf < u[:, None]).sum(axis=1), probs.shape[1] - 1).astype(np.int64)


def pretrain_discriminator(kind: str, human: HumanData, policy: Mapping[str, torch.Tensor],
                           config: PPOConfig, seed: int) -> tuple[dict, dict]:
    """Pre-train a GAIL/AIRL discriminator: human transitions vs the ``policy``'s own actions on
    human states, ``config.disc_pretrain_steps`` steps of ``config.disc_batch`` each.

    Returns (discriminator state_dict for ``ppo.train(discriminator_init=...)``, metrics).
    """
    configure_torch(config.threads)
    actor = policy_net(policy, "pretrain policy")
    dims = (actor[0].in_features, actor[-1].out_features)
    human.check_dims(*dims)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x646973,)))
    adversary = Adversary(kind, config, dims, torch.Generator().manual_seed(seed))
    losses = []
    for _ in range(config.disc_pretrain_steps):
        real = human_batch(human, rng.integers(0, len(human), config.disc_batch), actor)
        fake = policy_on_human_states(
            human, rng.integers(0, len(human), config.disc_batch), actor, rng)
        losses.append(adversary.update(real, fake))
    probe = rng.integers(0, len(human), min(len(human), 2048))
    metrics = {
        "steps": config.disc_pretrain_steps,
        "final_loss": float(np.mean(losses[-100:])) if losses else None,
        "d_human": adversary.d(human_batch(human, probe, actor)),
        "d_policy": adversary.d(policy_on_human_states(human, probe, actor, rng)),
    }
    return {k: v.clone() for k, v in adversary.net.state_dict().items()}, metrics
