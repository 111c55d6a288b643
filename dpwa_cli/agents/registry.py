"""The agent x reward pairs (the rows of ``pairs.yaml``, read by :mod:`dpwa_cli.layout`) as specs,
and the dispatch table from a pair's algorithm to its config class and trainer.

Agents: ``dqn``, ``wdqn`` (human transitions, removed gradually), ``wdqn-keep`` (kept),
``wdqn-rule`` and ``wdqn-keep-rule`` (the same with rule-policy episodes as the expert memory, the
paper code's reading, docs/paper-code.md §6.5), ``ppo``,
and the PPO-based baselines ``gail``, ``airl``, ``supervised`` (teacher forcing only), which bring
their own reward: it is named ``adv`` (the adversary's) for gail/airl and ``tf`` for supervised.
Rewards: ``human`` (r_Human) or a learned reward model's name (r_Human + log D): ``gan-ae``,
``gan-vae`` (all domains, one-hot actions) and, for the transfer study (§5.3, DQN_new),
``gan-vae-nohotel`` (trained without the hotel domain) and ``gan-vae-full-factored`` (all
domains), both with the factored domain ⊕ intent ⊕ slot action representation, and
``gan-vae-nohotel-nodomain`` (no hotel, intent ⊕ slot only: the intervention). The agent is the
same DQN in all of them; only the reward model differs.

A pair's config is finished once, by ``pipeline.train.config_for`` (its params groups, the
budget and the pair's :attr:`PairSpec.settings`); :func:`train_run` checks that it was, and
calls the algorithm's trainer.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from dpwa_cli.agents import dqn, ppo
from dpwa_cli.agents.buffers import HumanData
from dpwa_cli.agents.evaluation import EnvFn, RewardFn
from dpwa_cli.errors import DpwaError
from dpwa_cli.layout import (
    ALGORITHM_NAMES,
    PAIR_ROWS,
    PAIRS_FILE,
    REWARD_MODELS,
    TRANSFER_PREFIX,
    PairRow,
)

LEARNED_REWARDS = tuple(REWARD_MODELS)


def _dqn(spec: PairSpec, config: dqn.DQNConfig, seed: int, out_dir: Path, env_fn: EnvFn, *,
         reward_fn: RewardFn | None, human: HumanData | None,
         init_policy: Mapping | None, discriminator_init: Mapping | None, resume: bool) -> dict:
    if init_policy is not None or discriminator_init is not None:
        raise DpwaError(f"{spec.name}: DQN agents take no init_policy/discriminator_init")
    return dqn.train(env_fn, config, seed, out_dir, reward_fn=reward_fn,
                     human=human if config.warm_start != "none" else None, resume=resume)


def _ppo(spec: PairSpec, config: ppo.PPOConfig, seed: int, out_dir: Path, env_fn: EnvFn, *,
         reward_fn: RewardFn | None, human: HumanData | None,
         init_policy: Mapping | None, discriminator_init: Mapping | None, resume: bool) -> dict:
    if not spec.uses_discriminator_init and discriminator_init is not None:
        raise DpwaError(f"{spec.name}: takes no discriminator_init")
    needs_human = spec.needs_human or config.teacher_forcing_every > 0
    return ppo.train(env_fn, config, seed, out_dir, reward_fn=reward_fn,
                     human=human if needs_human else None, init_policy=init_policy,
                     discriminator_init=discriminator_init, resume=resume)


@dataclass(frozen=True)
class Algorithm:
    """What a pair's ``algorithm`` field selects: its config class (the params group of that
    name) and its trainer."""

    config: type
    train: Callable[..., dict]


#: algorithm -> its config and trainer: the dispatch table (a new algorithm: its agent module
#: and one entry here)
ALGORITHMS: dict[str, Algorithm] = {
    "dqn": Algorithm(dqn.DQNConfig, _dqn),
    "ppo": Algorithm(ppo.PPOConfig, _ppo),
}
if tuple(ALGORITHMS) != ALGORITHM_NAMES:  # pairs.yaml is checked against layout's names
    raise DpwaError(f"agents.registry: ALGORITHMS {tuple(ALGORITHMS)} differ from "
                    f"layout.ALGORITHM_NAMES {ALGORITHM_NAMES}")


@dataclass(frozen=True)
class PairSpec:
    """How one agent x reward pair trains, and which inputs its runs need."""

    name: str
    agent: str
    reward: str
    algorithm: str  # ALGORITHMS' key: the config group and trainer
    variant: str  # the params group besides the algorithm's (pairs.yaml)
    settings: tuple[tuple[str, Any], ...] = ()  # config fields the pair fixes
    transfer: bool = False  # trained and evaluated on the transfer study's goal domains

    @classmethod
    def of(cls, row: PairRow) -> PairSpec:
        """The row's spec; DpwaError naming pairs.yaml, the row and the field of a setting its
        algorithm's config has not, or of another type than the config's default."""
        if row.algorithm not in ALGORITHMS:
            raise DpwaError(f"{PAIRS_FILE.name}: pair {row.name}: field algorithm: unknown "
                            f"algorithm {row.algorithm!r} (expected one of "
                            f"{', '.join(ALGORITHMS)})")
        config = ALGORITHMS[row.algorithm].config
        defaults = {f.name: f.default for f in dataclasses.fields(config)}
        for field, value in row.settings:
            if field not in defaults:
                raise DpwaError(f"{PAIRS_FILE.name}: pair {row.name}: field settings: "
                                f"{field!r} is not a field of {config.__name__}")
            default = defaults[field]
            same = isinstance(value, bool) == isinstance(default, bool) and (
                default is dataclasses.MISSING or default is None
                or isinstance(value, type(default))
                or (isinstance(default, float) and isinstance(value, int)))
            if not same:
                raise DpwaError(f"{PAIRS_FILE.name}: pair {row.name}: field settings: {field}: "
                                f"expected a {type(default).__name__} like {config.__name__}'s "
                                f"default {default!r}, got {value!r}")
        return cls(row.name, row.agent, row.reward, row.algorithm, row.variant, row.settings,
                   row.transfer)

    def setting(self, field: str) -> Any:
        """The config field the pair fixes, or the config class's default."""
        return dict(self.settings).get(field, getattr(ALGORITHMS[self.algorithm].config, field))

    @property
    def warm_start(self) -> str:
        return self.setting("warm_start") if self.algorithm == "dqn" else "none"

    @property
    def ppo_reward(self) -> str:
        return self.setting("reward") if self.algorithm == "ppo" else "env"

    @property
    def rl_updates(self) -> bool:
        return self.setting("rl_updates") if self.algorithm == "ppo" else True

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


def _specs() -> dict[str, PairSpec]:
    """Every row of the table, and each transfer row's pair on every domain (``dqn-gan-vae-
    nohotel``: what ``dpwa train --agent dqn --reward gan-vae-nohotel`` trains ad hoc) where no
    row has that name."""
    specs = {name: PairSpec.of(row) for name, row in PAIR_ROWS.items()}
    for spec in list(specs.values()):
        everywhere = spec.name.removeprefix(TRANSFER_PREFIX)
        if spec.transfer and everywhere not in specs:
            specs[everywhere] = PairSpec(everywhere, spec.agent, spec.reward, spec.algorithm,
                                         spec.algorithm, spec.settings)
    return specs


#: every pair by name
PAIRS: dict[str, PairSpec] = _specs()


def _unknown(name: str) -> DpwaError:
    valid = ", ".join(s.name for s in PAIRS.values() if not s.transfer)
    return DpwaError(f"{name}: not a valid agent-reward pair (valid: {valid})")


def validate_pair(agent: str, reward: str) -> PairSpec:
    """The pair ``agent``-``reward`` (outside the transfer study), or DpwaError listing them."""
    spec = PAIRS.get(f"{agent}-{reward}")
    if spec is None or spec.transfer:
        raise _unknown(f"{agent}-{reward}")
    return spec


def pair_from_name(name: str) -> PairSpec:
    """``"wdqn-keep-gan-ae"``, ``"transfer-dqn-gan-vae-nohotel"`` -> its spec."""
    spec = PAIRS.get(name)
    if spec is None:
        raise _unknown(name)
    return spec


def check_config(spec: PairSpec, config: Any) -> None:
    """DpwaError unless ``config`` is the pair's algorithm's config with the pair's settings
    (``pipeline.train.config_for`` builds it so)."""
    cls = ALGORITHMS[spec.algorithm].config
    if not isinstance(config, cls):
        raise DpwaError(f"{spec.name}: expected a {cls.__name__}, got {type(config).__name__}")
    for field, value in spec.settings:
        if getattr(config, field) != value:
            raise DpwaError(f"{spec.name}: its config has {field}={getattr(config, field)!r}, "
                            f"the pair's is {value!r} (pairs.yaml)")


def train_run(spec: PairSpec, seed: int, config: Any, out_dir: Path, env_fn: EnvFn, *,
              reward_fn: RewardFn | None = None, human: HumanData | None = None,
              init_policy: Mapping[str, torch.Tensor] | None = None,
              discriminator_init: Mapping[str, torch.Tensor] | None = None,
              resume: bool = False) -> dict:
    """Train seed ``seed`` of the pair ``spec`` into ``out_dir``; returns its summary.

    ``config`` is the pair's finished config (:func:`check_config`). ``reward_fn`` must be given
    exactly when the pair uses a learned reward model.
    """
    if (spec.reward_model is not None) != (reward_fn is not None):
        raise DpwaError(f"{spec.name}: reward_fn must be given exactly for learned rewards "
                        f"(reward model: {spec.reward_model})")
    if spec.needs_human and human is None:
        raise DpwaError(f"{spec.name}: needs human transitions (the train table)")
    check_config(spec, config)
    return ALGORITHMS[spec.algorithm].train(
        spec, config, seed, out_dir, env_fn, reward_fn=reward_fn, human=human,
        init_policy=init_policy, discriminator_init=discriminator_init, resume=resume)
