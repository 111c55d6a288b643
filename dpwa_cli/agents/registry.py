"""The agent x reward pairs of the paper, and the single-seed entry point the ``train`` stage fans
out over seeds.

Agents: ``dqn``, ``wdqn`` (human transitions, removed gradually), ``wdqn-keep`` (kept), ``ppo``,
and the PPO-based baselines ``gail``, ``airl``, ``supervised`` (teacher forcing only), which bring
their own reward: it is named ``adv`` (the adversary's) for gail/airl and ``tf`` for supervised.
Rewards: ``human`` (r_Human) or a learned reward model's name (r_Human + log D): ``gan-ae``,
``gan-vae`` (all domains, one-hot actions) and, for the transfer study (§5.3, DQN_new),
``gan-vae-nohotel`` (trained without the hotel domain) and ``gan-vae-full-factored`` (all
domains), both with the factored domain ⊕ intent ⊕ slot action representation. The agent is the
same DQN in all of them; only the reward model differs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import torch

from dpwa_cli.agents import dqn, ppo
from dpwa_cli.agents.buffers import HumanData
from dpwa_cli.agents.evaluation import EnvFn, RewardFn
from dpwa_cli.errors import DpwaError

LEARNED_REWARDS = ("gan-ae", "gan-vae", "gan-vae-nohotel", "gan-vae-full-factored")


@dataclass(frozen=True)
class PairSpec:
    """How one agent x reward pair trains, and which inputs its runs need."""

    agent: str
    reward: str
    algorithm: str  # "dqn" or "ppo": which config group and train function
    warm_start: str = "none"  # DQNConfig.warm_start
    ppo_reward: str = "env"  # PPOConfig.reward
    rl_updates: bool = True  # PPOConfig.rl_updates

    @property
    def name(self) -> str:
        return f"{self.agent}-{self.reward}"

    @property
    def reward_model(self) -> str | None:
        """The learned reward model whose log D the run adds (None: r_Human only)."""
        return self.reward if self.reward in LEARNED_REWARDS else None

    @property
    def needs_human(self) -> bool:
        adversarial_or_tf = self.ppo_reward in ("gail", "airl") or not self.rl_updates
        return self.warm_start != "none" or (self.algorithm == "ppo" and adversarial_or_tf)

    @property
    def needs_init_policy(self) -> bool:
        """PPO-family runs start from the supervised (pretrain) policy."""
        return self.algorithm == "ppo"

    @property
    def uses_discriminator_init(self) -> bool:
        """GAIL/AIRL start from a pre-trained discriminator (adversarial.pretrain_discriminator)."""
        return self.ppo_reward in ("gail", "airl")


def _pairs() -> dict[tuple[str, str], PairSpec]:
    specs = []
    for reward in ("human", *LEARNED_REWARDS):
        specs.append(PairSpec("dqn", reward, "dqn"))
    for reward in ("human", "gan-ae", "gan-vae"):
        specs.append(PairSpec("wdqn", reward, "dqn", warm_start="remove"))
    for reward in ("human", "gan-ae"):
        specs.append(PairSpec("wdqn-keep", reward, "dqn", warm_start="keep"))
    specs.append(PairSpec("ppo", "human", "ppo", ppo_reward="env"))
    specs.append(PairSpec("ppo", "gan-vae", "ppo", ppo_reward="learned"))
    specs.append(PairSpec("gail", "adv", "ppo", ppo_reward="gail"))
    specs.append(PairSpec("airl", "adv", "ppo", ppo_reward="airl"))
    specs.append(PairSpec("supervised", "tf", "ppo", rl_updates=False))
    return {(s.agent, s.reward): s for s in specs}


PAIRS: dict[tuple[str, str], PairSpec] = _pairs()


def validate_pair(agent: str, reward: str) -> PairSpec:
    """The pair's spec, or DpwaError listing the valid pairs."""
    spec = PAIRS.get((agent, reward))
    if spec is None:
        valid = ", ".join(s.name for s in PAIRS.values())
        raise DpwaError(f"{agent}-{reward}: not a valid agent-reward pair (valid: {valid})")
    return spec


def pair_from_name(name: str) -> PairSpec:
    """``"wdqn-keep-gan-ae"`` -> its spec (the train stage's matrix values)."""
    for spec in PAIRS.values():
        if spec.name == name:
            return spec
    valid = ", ".join(s.name for s in PAIRS.values())
    raise DpwaError(f"{name}: not a valid agent-reward pair (valid: {valid})")


def train_run(agent: str, reward: str, seed: int, config: dqn.DQNConfig | ppo.PPOConfig,
              out_dir: Path, env_fn: EnvFn, *, reward_fn: RewardFn | None = None,
              human: HumanData | None = None,
              init_policy: Mapping[str, torch.Tensor] | None = None,
              discriminator_init: Mapping[str, torch.Tensor] | None = None,
              resume: bool = False) -> dict:
    """Train seed ``seed`` of ``agent``-``reward`` into ``out_dir``; returns its summary.

    ``config`` is the algorithm's params group; the pair fixes its variant fields (DQN
    ``warm_start``; PPO ``reward`` and ``rl_updates``), overriding what ``config`` says.
    ``reward_fn`` must be given exactly when the pair uses a learned reward model.
    """
    spec = validate_pair(agent, reward)
    if (spec.reward_model is not None) != (reward_fn is not None):
        raise DpwaError(f"{spec.name}: reward_fn must be given exactly for learned rewards "
                        f"(reward model: {spec.reward_model})")
    if spec.needs_human and human is None:
        raise DpwaError(f"{spec.name}: needs human transitions (the train table)")
    if spec.algorithm == "dqn":
        if not isinstance(config, dqn.DQNConfig):
            raise DpwaError(f"{spec.name}: expected a DQNConfig, got {type(config).__name__}")
        if init_policy is not None or discriminator_init is not None:
            raise DpwaError(f"{spec.name}: DQN agents take no init_policy/discriminator_init")
        config = replace(config, warm_start=spec.warm_start)
        return dqn.train(env_fn, config, seed, out_dir, reward_fn=reward_fn,
                         human=human if spec.warm_start != "none" else None, resume=resume)
    if not isinstance(config, ppo.PPOConfig):
        raise DpwaError(f"{spec.name}: expected a PPOConfig, got {type(config).__name__}")
    config = replace(config, reward=spec.ppo_reward, rl_updates=spec.rl_updates)
    if not spec.rl_updates and config.teacher_forcing_every == 0:
        raise DpwaError(f"{spec.name}: teacher_forcing_every must be > 0 (it is the only update)")
    if not spec.uses_discriminator_init and discriminator_init is not None:
        raise DpwaError(f"{spec.name}: takes no discriminator_init")
    needs_human = spec.needs_human or config.teacher_forcing_every > 0
    return ppo.train(env_fn, config, seed, out_dir, reward_fn=reward_fn,
                     human=human if needs_human else None, init_policy=init_policy,
                     discriminator_init=discriminator_init, resume=resume)
