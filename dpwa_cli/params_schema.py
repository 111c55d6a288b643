"""The schema of ``params.yaml``: every key the pipeline reads, its type and its allowed range.

:func:`validate` checks a whole params mapping (``dvc exp run -S`` edits the file, so the file
is the truth) before any stage does work: an unknown key, a wrong type or an out-of-range value
is one DpwaError naming the user's dotted key (``params.yaml: dqn.lr: expected a positive
number, got -0.1``). Keys may be absent (the stage that needs one says so); what is present must
be right. The choices below mirror library constants; tests/test_params.py keeps them in step.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from dpwa_cli.errors import DpwaError, cut, shown
from dpwa_cli.layout import REWARD_MODEL_NAMES
from dpwa_cli.multiwoz.ontology import DOMAINS
from dpwa_cli.sim.world import GOAL_MODEL_CHOICES, WORLD_NAMES

#: how the seeds of a stage run (dpwa_cli.pipeline.executor)
EXECUTORS = ("local", "submitit")
#: the raw MultiWOZ files a split may name (dpwa_cli.data.splits.SPLIT_FILES)
SPLIT_FILES = ("train.json.zip", "val.json.zip", "test.json.zip")


# ------------------------------------------------------------------------------ value checks
def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _as_number(v: Any) -> float | None:
    """``v`` as a finite float (ints, floats, and the ``1e-3`` strings YAML 1.1 leaves), or None."""
    if isinstance(v, bool):
        return None
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            return None
    if isinstance(v, int | float) and math.isfinite(v):
        return float(v)
    return None


def _got(v: Any) -> str:
    if isinstance(v, str) and _as_number(v) is not None:
        return f"{shown(v)} (a string: write it without quotes)"
    return shown(v)


# ------------------------------------------------------------------ what the consumers take
#: the largest count any consumer holds: numpy's and torch's sizes and frame counters are 64-bit
#: signed integers, as are the compiled kernel's Py_ssize_t / long long arguments
INT64_MAX = 2**63 - 1
#: the largest seed: torch's ``manual_seed`` (global and per Generator) takes at most 2**64 - 1
#: (numpy's SeedSequence and ``random.Random`` take any non-negative integer)
SEED_MAX = 2**64 - 1
#: how far past ``base.seed`` a stage seeds torch: the reward GAN's evaluation and validation
#: generators are seeded with base.seed + 1 and + 2 (reward/gan.py)
BASE_SEED_OFFSET = 2
#: the largest thread count: ``torch.set_num_threads`` takes a C int
THREADS_MAX = 2**31 - 1
_COUNT_CAP = (INT64_MAX, "counts are 64-bit integers in numpy and torch")


@dataclass(frozen=True)
class Int:
    """An integer (not a bool, not a string) in [lo, hi], and at most ``cap`` (what the value's
    consumer takes, and why: by default a 64-bit count)."""

    lo: int | None = None
    hi: int | None = None
    nullable: bool = False
    cap: tuple[int, str] = _COUNT_CAP

    def check(self, v: Any) -> str | None:
        if v is None and self.nullable:
            return None
        if not _is_int(v) or (self.lo is not None and v < self.lo) or (
                self.hi is not None and v > self.hi):
            return f"expected {self.describe()}, got {_got(v)}"
        top, why = self.cap
        if v > top:
            return f"expected {self.describe()} of at most {top} ({why}), got {_got(v)}"
        return None

    def describe(self) -> str:
        what = {None: "an integer", 0: "a non-negative integer", 1: "a positive integer"}.get(
            self.lo, f"an integer >= {self.lo}") if self.hi is None else \
            f"an integer in [{self.lo}, {self.hi}]"
        return what + (" or null" if self.nullable else "")


@dataclass(frozen=True)
class Num:
    """A finite number in a range; ``lo_open``/``hi_open`` exclude the bound itself."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def check(self, v: Any) -> str | None:
        x = _as_number(v)
        ok = x is not None
        if ok and self.lo is not None:
            ok = x > self.lo if self.lo_open else x >= self.lo
        if ok and self.hi is not None:
            ok = x < self.hi if self.hi_open else x <= self.hi
        return None if ok else f"expected {self.describe()}, got {_got(v)}"

    def describe(self) -> str:
        if (self.lo, self.hi, self.lo_open, self.hi_open) == (0, None, True, False):
            return "a positive number"
        if (self.lo, self.hi) == (0, None):
            return "a non-negative number"
        if (self.lo, self.hi, self.lo_open, self.hi_open) == (0, 1, False, False):
            return "a probability in [0, 1]"
        if self.lo is None and self.hi is None:
            return "a number"
        return (f"a number in {'(' if self.lo_open else '['}{self.lo}, {self.hi}"
                f"{')' if self.hi_open else ']'}")


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of strings (or null when ``nullable``)."""

    options: tuple[str, ...]
    nullable: bool = False

    def check(self, v: Any) -> str | None:
        if (v is None and self.nullable) or (isinstance(v, str) and v in self.options):
            return None
        return f"expected one of {', '.join(self.options)}{' or null' if self.nullable else ''}" \
               f", got {_got(v)}"


@dataclass(frozen=True)
class Bool:
    def check(self, v: Any) -> str | None:
        return None if isinstance(v, bool) else f"expected true or false, got {_got(v)}"


@dataclass(frozen=True)
class Text:
    def check(self, v: Any) -> str | None:
        return None if isinstance(v, str) and v else f"expected a non-empty string, got {_got(v)}"


@dataclass(frozen=True)
class Subset:
    """A list of distinct names from ``options`` (at least ``least`` of them)."""

    options: tuple[str, ...]
    what: str
    least: int = 1

    def check(self, v: Any) -> str | None:
        if not isinstance(v, list | tuple) or len(v) < self.least:
            n = "a list" if self.least == 0 else f"a list of at least {self.least}"
            return f"expected {n} of {', '.join(self.options)}, got {_got(v)}"
        for item in v:
            if item not in self.options:
                return f"unknown {self.what} {shown(item)} (expected some of " \
                       f"{', '.join(self.options)})"
        if len(set(v)) != len(v):
            return f"lists a {self.what} twice: {shown(list(v))}"
        return None


@dataclass(frozen=True)
class Seeds:
    """``train.seeds``: a positive count n (seeds 0..n-1) or a non-empty list of distinct seeds,
    each a torch seed (at most :data:`SEED_MAX`)."""

    def check(self, v: Any) -> str | None:
        if _is_int(v) and v >= 1:
            top, why = _COUNT_CAP
            return None if v <= top else f"expected a count of at most {top} ({why}), got {v}"
        if isinstance(v, list) and v and all(_is_int(s) and s >= 0 for s in v) \
                and len(set(v)) == len(v):
            big = [s for s in v if s > SEED_MAX]
            return None if not big else (
                f"seed {big[0]}: expected at most {SEED_MAX} (torch's manual_seed takes at most "
                "2**64 - 1)")
        return "expected a positive count or a non-empty list of distinct non-negative " \
               f"integers, got {_got(v)}"


@dataclass(frozen=True)
class SplitMaps:
    """``data.split_maps``: profile name -> {train, val, test: one of the raw split files}."""

    def check(self, v: Any) -> str | None:
        if not isinstance(v, dict) or not v:
            return f"expected a mapping of profile -> {{train, val, test}}, got {_got(v)}"
        return None

    def children(self, v: dict) -> dict[str, Any]:
        split = {s: Choice(SPLIT_FILES) for s in ("train", "val", "test")}
        return {str(name): split for name in v}


POS = Int(1)
NONNEG = Int(0)
#: base.seed: a torch seed after the largest offset a stage adds to it
BASE_SEED = Int(0, cap=(SEED_MAX - BASE_SEED_OFFSET, "torch's manual_seed takes at most "
                        f"2**64 - 1 and the reward GAN adds {BASE_SEED_OFFSET}"))
THREADS = Int(1, cap=(THREADS_MAX, "torch.set_num_threads takes a C int"))
RATE = Num(0, None, lo_open=True)  # learning rates, temperatures, clips: > 0
PROB = Num(0, 1)
DECAY = Num(0, 1, lo_open=True)  # multiplicative decays: (0, 1]
ANY = Num()
DOMAIN_LIST = Subset(DOMAINS, "goal domain")

#: params.yaml's groups: key -> a check, or a nested group (a dict)
SCHEMA: dict[str, Any] = {
    "base": {"seed": BASE_SEED, "profile": Text()},
    "data": {"source": Choice(("mirror", "url")), "mirror_dir": Text(), "split_map": Text(),
             "split_maps": SplitMaps()},
    "vocab": {"size": POS, "recipe": Choice(("reference", "frequency")),
              "counts": Choice(("train", "da_slot_cnt"))},
    "goals": {"model": Choice(GOAL_MODEL_CHOICES)},
    "autoencoder": {"hidden": POS, "latent": POS, "lr": RATE, "epochs": POS, "batch_size": POS,
                    "l2": Num(0)},
    "reward": {"noise_dim": POS, "gen_hidden": POS, "gen_action_hidden": POS,
               "gen_state_hidden": POS, "disc_state_proj": POS, "disc_action_proj": POS,
               "disc_hidden": POS, "dropout": Num(0, 1, hi_open=True), "lr": RATE,
               "optimizer": Choice(("adam", "rmsprop")), "epochs": POS, "batch_size": POS,
               "d_steps": POS, "tau": RATE, "history_size": POS, "neg_generated": PROB,
               "neg_swapped": PROB, "neg_history": PROB,
               "g_loss": Choice(("nonsaturating", "paper")), "wgan": Bool(), "wgan_clip": RATE,
               "n_eval_generated": POS, "report_domains": Subset(DOMAINS, "goal domain", 0)},
    "pretrain": {"policy": {"hidden": POS, "lr": RATE, "batch_size": POS, "epochs": POS,
                            "patience": POS, "max_grad_norm": RATE, "threads": THREADS},
                 "eval_dialogues": POS},
    "train": {"seeds": Seeds(), "frames": POS, "eval_every": POS, "eval_episodes": POS,
              "success_criterion": Choice(("success", "complete")),
              "monitor_reward": Choice(REWARD_MODEL_NAMES, nullable=True),
              "world": Choice(WORLD_NAMES)},
    # frames: the transfer pairs' frames per seed (null: train.frames)
    "transfer": {"domains": DOMAIN_LIST, "frames": Int(1, nullable=True)},
    # how seeds run, never what they compute: no stage depends on this group
    "execution": {"workers": POS, "executor": Choice(EXECUTORS)},
    "evaluate": {"dialogues": POS, "worlds": Subset(WORLD_NAMES, "world")},
    "dqn": {"hidden": POS, "lr": RATE, "lr_decay_step": POS, "lr_decay": DECAY, "gamma": PROB,
            "batch_size": POS, "replay_size": POS, "epsilon_start": PROB, "epsilon_end": PROB,
            "epsilon_frames": Int(1, nullable=True), "train_every": POS, "train_start": NONNEG,
            "train_iterations": POS, "target_update_every": POS,
            "loss": Choice(("mse", "huber")), "huber_delta": RATE, "expert_share": PROB,
            "expert_decay_frames": POS, "human_turn_reward": ANY, "human_final_reward": ANY,
            "expert_source": Choice(("corpus", "rule")), "rule_episodes": POS,
            "expert_batching": Choice(("mixed", "separate")), "threads": THREADS},
}
# paper_code: the rule-expert pairs' frames per seed (null: train.frames), then dqn keys it overlays
SCHEMA["paper_code"] = {"frames": Int(1, nullable=True),
                        **{k: v for k, v in SCHEMA["dqn"].items() if k != "expert_source"}}
#: PPO's own keys (agents.ppo.PPOConfig)
_PPO = {"hidden": POS, "actor_lr": RATE, "critic_lr": RATE, "lr_decay_step": POS,
        "lr_decay": DECAY, "gamma": PROB, "gae_lambda": PROB, "batch_frames": POS, "epochs": POS,
        "minibatch_size": POS, "clip": Num(0, 1, lo_open=True, hi_open=True),
        "entropy_coef": Num(0), "max_grad_norm": RATE, "critic_warmup_episodes": NONNEG,
        "learned_baseline": Bool(), "baseline_window": POS,
        "teacher_forcing_every": NONNEG, "teacher_forcing_steps": POS,
        "teacher_forcing_batch": POS, "threads": THREADS}
#: the GAIL/AIRL adversary's keys (agents.adversarial.AdversaryConfig; gamma and threads are
#: PPO's), in the same groups: the ppo group's apply to both adversaries, gail/airl's to one
_ADVERSARY = {"gail_reward": Choice(("log_d", "d")), "disc_hidden": POS, "airl_hidden": POS,
              "disc_lr": RATE, "disc_batch": POS, "disc_updates": POS, "disc_every": POS,
              "disc_grad_clip": RATE, "disc_pretrain_steps": POS, "disc_pretrain_frames": POS,
              "disc_pretrain_eval_every": POS, "disc_pretrain_patience": POS,
              "disc_target_auc": Num(0.5, 1), "disc_gate_accuracy": Num(0.5, 1),
              "adv_reward_clip": Num(0), "add_env_reward": Bool()}
# ppo.frames: the PPO family's frames per seed (null: train.frames); only the ppo group has it
SCHEMA.update({"ppo": {**_PPO, **_ADVERSARY, "frames": Int(1, nullable=True)},
               **{group: {**_PPO, **_ADVERSARY} for group in ("gail", "airl", "supervised")}})

#: the keys (and whole groups) dvc.yaml's stages read or interpolate; tests/test_layout.py
#: keeps this equal to dvc.yaml
PIPELINE_KEYS: tuple[str, ...] = (
    "base.seed", "base.profile", "data.source", "data.mirror_dir", "data.split_map",
    "data.split_maps", "vocab.size", "vocab.recipe", "vocab.counts", "goals.model",
    "autoencoder", "reward", "pretrain", "train.seeds", "train.frames", "train.eval_every",
    "train.eval_episodes", "train.world", "train.success_criterion", "train.monitor_reward",
    "transfer", "evaluate", "dqn", "paper_code", "ppo", "gail", "airl", "supervised")

#: keys a user might expect to set that the pipeline sets itself, with where to set them instead
SET_ELSEWHERE = {
    **{f"{g}.{k}": v for g in ("dqn", "paper_code", "ppo", "gail", "airl", "supervised")
       for k, v in (("max_frames", "train.frames"), ("eval_every", "train.eval_every"),
                    ("eval_episodes", "train.eval_episodes"))},
    "dqn.warm_start": "the agent name (dqn, wdqn, wdqn-keep)",
    "paper_code.warm_start": "the agent name (wdqn-rule, wdqn-keep-rule)",
    "paper_code.expert_source": "the agent name (wdqn-rule, wdqn-keep-rule: rule)",
    **{f"{g}.{k}": "the agent name" for g in ("ppo", "gail", "airl", "supervised")
       for k in ("reward", "rl_updates")},
    "autoencoder.kind": "the stage name (autoencoder@vae|ae)", "autoencoder.seed": "base.seed",
    "reward.seed": "base.seed", "pretrain.policy.seed": "base.seed",
    "reward.exclude_domains": "the stage name (reward@gan-*-nohotel)",
    "reward.action_repr": "the stage name (reward@gan-*-full|fullfactored|nohotel|nohotel-nodomain)",
    "pretrain.policy.n_actions": "vocab.size",
    "train.workers": "execution.workers", "train.executor": "execution.executor",
}


# ------------------------------------------------------------------------------- validation
def validate(params: Any, where: str = "params.yaml") -> None:
    """Check a whole params mapping against :data:`SCHEMA`; DpwaError ``<where>: <key>: ...``
    on the first problem (keys in file order)."""
    if not isinstance(params, Mapping):
        raise DpwaError(f"{where}: expected a mapping of parameter groups at the top level")
    _walk(params, SCHEMA, "", where)
    _cross_checks(params, where)


def validate_pipeline(params: Any, where: str = "params.yaml") -> None:
    """:func:`validate`, and every key of :data:`PIPELINE_KEYS` present: the whole file the
    pipeline runs on (DVC reads these keys before any stage could name a missing one)."""
    if params is None or params == {}:
        raise DpwaError(empty_file(where))
    validate(params, where)
    for key in PIPELINE_KEYS:
        node: Any = params
        for part in key.split("."):
            if not isinstance(node, Mapping) or part not in node:
                raise DpwaError(f"{where}: {key}: missing (a stage of dvc.yaml reads it)")
            node = node[part]


def empty_file(where: str) -> str:
    """The message for an empty params file (no group at all)."""
    groups = dict.fromkeys(k.split(".")[0] for k in PIPELINE_KEYS)
    return f"{where}: empty (expected the parameter groups {', '.join(groups)})"


def check(key: str, value: Any, where: str | None = None) -> Any:
    """Check one dotted ``key``'s ``value`` (a command-line override such as ``--frames``);
    returns it, or raises DpwaError ``<where>: expected ...`` (``where`` defaults to the key)."""
    rule: Any = SCHEMA
    for part in key.split("."):
        rule = rule.get(part) if isinstance(rule, dict) else None
    if rule is None or isinstance(rule, dict):
        raise DpwaError(f"{key}: not a params.yaml setting")
    problem = rule.check(value)
    if problem:
        raise DpwaError(f"{where or key}: {problem}")
    return value


def _walk(node: Mapping, schema: Mapping[str, Any], prefix: str, where: str) -> None:
    for key, value in node.items():
        dotted = cut(f"{prefix}{key}")
        rule = schema.get(key) if isinstance(key, str) else None
        if rule is None:
            raise DpwaError(f"{where}: {dotted}: {_unknown(dotted, key, schema)}")
        if isinstance(rule, dict):
            if not isinstance(value, Mapping):
                raise DpwaError(f"{where}: {dotted}: expected a mapping of keys, "
                                f"got {_got(value)}")
            _walk(value, rule, f"{dotted}.", where)
            continue
        problem = rule.check(value)
        if problem:
            raise DpwaError(f"{where}: {dotted}: {problem}")
        if hasattr(rule, "children"):
            _walk(value, rule.children(value), f"{dotted}.", where)


def _unknown(dotted: str, key: Any, schema: Mapping[str, Any]) -> str:
    if dotted in SET_ELSEWHERE:
        return f"not a setting here (set by {SET_ELSEWHERE[dotted]})"
    close = difflib.get_close_matches(str(key), list(schema), n=1, cutoff=0.6)
    parent = dotted.rpartition(".")[0]
    hint = f"did you mean {f'{parent}.' if parent else ''}{close[0]}?" if close else \
        f"known: {', '.join(schema)}"
    return f"unknown key ({hint})"


def _cross_checks(p: Mapping, where: str) -> None:
    """Rules between keys: the negative shares sum to 1; epsilon decays; the split map names a
    profile."""
    reward = p.get("reward") or {}
    shares = {k: reward[k] for k in ("neg_generated", "neg_swapped", "neg_history") if k in reward}
    if shares:
        if len(shares) < 3:
            missing = sorted({"neg_generated", "neg_swapped", "neg_history"} - set(shares))
            raise DpwaError(f"{where}: reward.{missing[0]}: missing (the three reward.neg_* "
                            "shares are set together and sum to 1)")
        total = sum(_as_number(v) for v in shares.values())
        if abs(total - 1.0) > 1e-6:
            parts = " + ".join(f"{k} {v}" for k, v in shares.items())
            raise DpwaError(f"{where}: reward.neg_*: expected shares summing to 1, got {parts} "
                            f"= {total:.6g}")
    dqn = p.get("dqn") or {}
    if "epsilon_start" in dqn and "epsilon_end" in dqn and \
            _as_number(dqn["epsilon_end"]) > _as_number(dqn["epsilon_start"]):
        raise DpwaError(f"{where}: dqn.epsilon_end: expected at most dqn.epsilon_start "
                        f"({dqn['epsilon_start']}: exploration decays), got {dqn['epsilon_end']}")
    data = p.get("data") or {}
    if "split_map" in data:
        maps = data.get("split_maps") or {"paper": None, "mirror": None}
        if data["split_map"] not in maps:
            raise DpwaError(f"{where}: data.split_map: expected one of "
                            f"{', '.join(sorted(maps))}, got {_got(data['split_map'])}")
