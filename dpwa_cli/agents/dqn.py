"""DQN, WDQN and WDQN-keep (Li et al. 2020 §4.3; ConvLab ``rule_dqn`` settings, docs/paper-code.md §6.4).

Plain target-network DQN: y = r + γ(1 − done) max_a Q_target(s', a), MSE (or Huber) on Q(s, a),
with r = r_Human + ``reward_fn(s, a)`` (log D of a frozen learned reward model, or nothing).
WDQN (``warm_start="remove"``) also samples transitions from an expert memory, with a share
of each batch that decays linearly to zero; WDQN-keep (``"keep"``) samples them at a fixed share
throughout. The expert memory is the training set's human turns (``expert_source="corpus"``, the
paper's text) or rule-policy episodes played in the training world (``"rule"``, the paper's code,
docs/paper-code.md §6.4-§6.5); ``expert_batching="separate"`` trains on whole expert batches beside
whole own batches (1:1 at a share of 0.5), as the paper's code does, instead of mixing them.
Every learning-curve row records the Q-values' health on both memories (:func:`q_diagnostics`).

Speed: the network, its hand-written gradient and Adam live in :mod:`dpwa_cli.agents.qlearner`,
whose compiled kernel runs a whole 500-step round in one call (checked against autograd +
torch.optim.Adam in tests); acting uses the same kernel. The learned reward is added to stored
transitions in batches (D is frozen, so this equals recomputing it per sample). numpy's BLAS
runs single-threaded: importing dpwa_cli pins it (dpwa_cli/threads.py).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from dpwa_cli.agents.buffers import HumanData, ReplayBuffer
from dpwa_cli.agents.evaluation import EnvFn, EpisodeStream, RewardFn, RunningMeans, space_dims
from dpwa_cli.agents.loop import RunRecord
from dpwa_cli.agents.qlearner import QLearner
from dpwa_cli.agents.rule_expert import ExpertFn, rule_expert, rule_memory
from dpwa_cli.errors import DpwaError
from dpwa_cli.seeding import configure_torch

EXPERT_SOURCES = ("corpus", "rule")
EXPERT_BATCHING = ("mixed", "separate")


@dataclass
class DQNConfig:
    """The ``dqn`` params group. Defaults: ConvLab ``rule_dqn`` unless a comment says otherwise."""

    hidden: int = 100  # Q-network 392 -> [hidden ReLU] -> 300
    lr: float = 1e-3  # Adam
    lr_decay_step: int = 1000  # StepLR step size, in frames
    lr_decay: float = 0.999  # StepLR gamma
    gamma: float = 0.9  # discount
    batch_size: int = 16
    replay_size: int = 50_000
    epsilon_start: float = 0.1  # ε-greedy, linear from start to end ...
    epsilon_end: float = 0.01
    epsilon_frames: int | None = None  # ... over this many frames (None: max_frames)
    train_every: int = 200  # a training round every this many frames ...
    train_start: int = 32  # ... once the replay holds more than this many transitions
    train_iterations: int = 500  # gradient steps per round
    target_update_every: int = 300  # hard target-network copy, in frames
    loss: str = "mse"  # "mse" (reference) or "huber"
    huber_delta: float = 1.0
    max_frames: int = 500_000
    eval_every: int = 5_000  # ours (reference: 1000 frames x 100 dialogues, doubling env cost)
    eval_episodes: int = 100  # fixed goal seeds, see evaluation.eval_goal_seeds
    warm_start: str = "none"  # "none" (DQN), "remove" (WDQN), "keep" (WDQN-keep)
    expert_share: float = 0.5  # share of each batch drawn from human transitions at frame 0 ...
    expert_decay_frames: int = 50_000  # ... falling linearly to 0 by this frame ("remove" only)
    expert_source: str = "corpus"  # "corpus": the train table's human turns (the paper's text);
    #   "rule": rule-policy episodes in the training world (the paper's code: 1000 episodes)
    rule_episodes: int = 1000  # episodes the rule policy plays into the expert memory ("rule")
    expert_batching: str = "mixed"  # "mixed": each transition of a batch from the expert memory
    #   with probability share; "separate": whole expert batches beside whole own batches
    #   (the paper's code: one of each per step, 1:1, at share 0.5)
    human_turn_reward: float = -1.0  # r_Human of a human turn (match the env's per-turn reward)
    human_final_reward: float = 80.0  # r_Human of a human dialogue's last turn (a success)
    threads: int = 1  # torch intra-op threads

    def validate(self) -> None:
        checks = {
            "warm_start": self.warm_start in ("none", "remove", "keep"),
            "expert_source": self.expert_source in EXPERT_SOURCES,
            "expert_batching": self.expert_batching in EXPERT_BATCHING,
            "loss": self.loss in ("mse", "huber"),
            "expert_share": 0.0 <= self.expert_share <= 1.0,
            "gamma": 0.0 <= self.gamma <= 1.0,
            "train_every": 0 < self.train_every <= self.replay_size,  # learned rewards pend
        }
        for name in ("hidden", "batch_size", "replay_size", "train_iterations",
                     "target_update_every", "max_frames", "eval_every", "eval_episodes",
                     "lr_decay_step", "expert_decay_frames", "rule_episodes", "threads"):
            checks[name] = getattr(self, name) > 0
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise DpwaError(f"dqn config: invalid {', '.join(bad)} ({asdict(self)})")


def epsilon(frame: int, c: DQNConfig) -> float:
    span = c.epsilon_frames or c.max_frames
    return c.epsilon_start + (c.epsilon_end - c.epsilon_start) * min(1.0, frame / span)


def learning_rate(frame: int, c: DQNConfig) -> float:
    """StepLR(lr_decay_step, lr_decay) stepped once per frame, in closed form."""
    return c.lr * c.lr_decay ** (frame // c.lr_decay_step)


def expert_share(frame: int, c: DQNConfig) -> float:
    """Share of each training batch sampled from the human transitions at ``frame``."""
    if c.warm_start == "none":
        return 0.0
    if c.warm_start == "keep":
        return c.expert_share
    return c.expert_share * max(0.0, 1.0 - frame / c.expert_decay_frames)


def _sample(rng: np.random.Generator, n: int, own: ReplayBuffer, expert: ReplayBuffer | None,
            share: float):
    """n transitions: each from ``expert`` with probability ``share``, else from ``own``."""
    from_expert = rng.random(n) < share if expert is not None and share > 0 else np.zeros(n, bool)
    k = int(from_expert.sum())
    parts = {}
    for name in ("states", "actions", "rewards", "next_states", "dones"):
        mine = getattr(own, name)
        parts[name] = np.empty((n, *mine.shape[1:]), mine.dtype)
    own_idx = rng.integers(0, len(own), n - k)
    for name, arr in parts.items():
        arr[~from_expert] = getattr(own, name)[own_idx]
    if k:
        exp_idx = rng.integers(0, len(expert), k)
        for name, arr in parts.items():
            arr[from_expert] = getattr(expert, name)[exp_idx]
    return parts, k / n


def _sample_separate(rng: np.random.Generator, iterations: int, batch_size: int,
                     own: ReplayBuffer, expert: ReplayBuffer, share: float):
    """Whole batches, the paper code's way: ``iterations`` own batches, and before k of them an
    expert batch, k = iterations · share / (1 − share) rounded (all of them at share ≥ 0.5), so
    the expert transitions' share of the round is ``share`` (1:1 at 0.5, as the paper's code)."""
    k = iterations if share >= 0.5 else int(round(iterations * share / (1.0 - share)))
    # iteration i has an expert batch when the running count floor((i+1)k/n) steps up
    marks = (np.arange(1, iterations + 1) * k) // iterations - (np.arange(iterations) * k) // iterations
    own_idx = rng.integers(0, len(own), iterations * batch_size).reshape(iterations, batch_size)
    exp_idx = rng.integers(0, len(expert), k * batch_size).reshape(k, batch_size)
    order, j = [], 0  # (buffer, indices) per step, in training order
    for i in range(iterations):
        if marks[i]:
            order.append((expert, exp_idx[j]))
            j += 1
        order.append((own, own_idx[i]))
    parts = {name: np.concatenate([getattr(buf, name)[idx] for buf, idx in order])
             for name in ("states", "actions", "rewards", "next_states", "dones")}
    return parts, k / (iterations + k)


#: states (transitions) per memory on which each curve row measures the Q-values
DIAG_TRANSITIONS = 1000
_DIAG_KEY = 0x716469  # spawn key of the diagnostics' own generator
#: the curve columns :func:`q_diagnostics` adds
DIAG_COLUMNS = ("q_own", "q_expert", "td_own", "td_expert")


STATS = ("train_return", "train_success", "train_bonus", "loss", "expert_share")


@dataclass
class DQNRun:
    """The state of one DQN-family run: what resume.pt holds (learner, replay, ``rng``, the
    episode stream, counters), the expert transitions, and the replay slots still waiting for the
    learned reward.

    Seeding: torch (the generator of :func:`new_run`) draws only the initial weights; all later
    randomness is ``rng``."""

    c: DQNConfig
    learner: QLearner
    replay: ReplayBuffer
    expert: ReplayBuffer | None
    rng: np.random.Generator
    stream: EpisodeStream
    reward_fn: RewardFn | None
    stats: RunningMeans = field(default_factory=lambda: RunningMeans(STATS))
    frame: int = 0
    ep_return: float = 0.0
    unshaped: list[int] = field(default_factory=list)  # replay slots still waiting for reward_fn

    def act(self, obs: np.ndarray, eps: float) -> int:
        """ε-greedy: a uniform action with probability ``eps``, else the greedy one."""
        if eps > 0.0 and self.rng.random() < eps:
            return int(self.rng.integers(self.learner.online.dims[2]))
        return self.learner.online.greedy(obs)

    def greedy(self, obs: np.ndarray) -> int:
        return self.act(obs, 0.0)

    def counters(self) -> dict:
        return {"ep_return": self.ep_return}

    def state_dict(self) -> dict:
        """Learner, replay and stream, as resume.pt stores them (after the counters)."""
        return {"learner": self.learner.state_dict(), "replay": self.replay.state_dict(),
                "stream": self.stream.state_dict()}

    def load_state_dict(self, saved: dict) -> None:
        """Continue from a resume.pt payload (:meth:`counters`, ``rng`` and :meth:`state_dict`)."""
        self.rng.bit_generator.state = saved["rng"]
        self.learner.load_state_dict(saved["learner"])
        self.replay.load_state_dict(saved["replay"])
        self.stream.load_state_dict(saved["stream"])
        self.frame, self.ep_return = saved["frame"], saved["ep_return"]


def new_run(c: DQNConfig, stream: EpisodeStream, seed: int, human: HumanData | None,
            reward_fn: RewardFn | None, rule_env=None, expert_fn: ExpertFn = rule_expert
            ) -> DQNRun:
    """A fresh run: the Q-networks initialised from ``seed``, an empty replay, the expert
    memory (warm-start variants: the human turns with r_Human, or ``c.rule_episodes`` episodes
    of ``expert_fn``'s policy played in ``rule_env`` with its rewards; both plus ``reward_fn``)
    and ``rng``."""
    state_dim, _ = dims = space_dims(stream.env)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x64716E,)))
    learner = QLearner(dims, c.hidden, c.gamma, c.huber_delta if c.loss == "huber" else None,
                       torch.Generator().manual_seed(seed))
    expert = None
    if c.warm_start != "none" and c.expert_source == "rule":
        expert = rule_memory(rule_env, expert_fn(rule_env), seed, c.rule_episodes, reward_fn)
    elif c.warm_start != "none":
        expert = ReplayBuffer(len(human), state_dim)
        expert.fill(human.states, human.actions,
                    human.rewards(c.human_turn_reward, c.human_final_reward, reward_fn),
                    human.next_states, human.dones)
    return DQNRun(c, learner, ReplayBuffer(c.replay_size, state_dim), expert, rng, stream,
                  reward_fn)


def env_step(run: DQNRun) -> None:
    """One ε-greedy frame: act, store the transition (its learned reward pending), and start the
    next episode when this one ends."""
    state = run.stream.obs
    action = run.act(state, epsilon(run.frame, run.c))
    next_state, reward, done, info = run.stream.step(action)
    run.frame += 1
    slot = run.replay.add(state, action, reward, next_state, done)
    if run.reward_fn is not None:
        run.unshaped.append(slot)
    run.ep_return += reward
    if done:
        run.stats.add("train_return", run.ep_return)
        if info.get("success") is not None:
            run.stats.add("train_success", float(info["success"]))
        run.ep_return = 0.0
        run.stream.reset()


def flush_rewards(run: DQNRun) -> None:
    """Add the learned reward to the stored transitions waiting for it, in one batch (D is
    frozen, so this equals computing it per transition)."""
    if run.reward_fn is not None and run.unshaped:
        idx = np.asarray(run.unshaped)
        bonus = np.asarray(run.reward_fn(run.replay.states[idx], run.replay.actions[idx]),
                           np.float32)
        run.replay.rewards[idx] += bonus
        run.stats.add("train_bonus", bonus.sum(), len(idx))
        run.unshaped.clear()


def train_round(run: DQNRun) -> None:
    """``train_iterations`` gradient steps on batches from the replay (and the expert share)."""
    c = run.c
    share = expert_share(run.frame, c)
    if c.expert_batching == "separate" and run.expert is not None and share > 0:
        batch, got = _sample_separate(run.rng, c.train_iterations, c.batch_size, run.replay,
                                      run.expert, share)
    else:
        batch, got = _sample(run.rng, c.train_iterations * c.batch_size, run.replay, run.expert,
                             share)
    y = run.learner.targets(batch["rewards"], batch["next_states"], batch["dones"])
    run.stats.add("loss", run.learner.train_round(batch["states"], batch["actions"], y,
                                                  c.batch_size, learning_rate(run.frame, c)))
    run.stats.add("expert_share", got)


def q_diagnostics(run: DQNRun) -> dict[str, float | None]:
    """The Q-values' health on up to :data:`DIAG_TRANSITIONS` transitions of the agent's own
    replay and of the expert memory: ``q_*`` the mean of max_a Q(s, a) (a bounded return bounds
    it, docs/reference.md "Q-value bound"), ``td_*`` the mean squared TD error against today's
    target net. Measured, never trained on: the transitions come from a generator of their own
    (run seed and frame), so the run draws and learns exactly what it would without them."""
    rng = np.random.default_rng(np.random.SeedSequence(run.stream.run_seed,
                                                       spawn_key=(_DIAG_KEY, run.frame)))
    out: dict[str, float | None] = {}
    for name, memory in (("own", run.replay), ("expert", run.expert)):
        q = td = None
        if memory is not None and len(memory):
            idx = np.sort(rng.choice(len(memory), min(DIAG_TRANSITIONS, len(memory)),
                                     replace=False))
            values = run.learner.online.q_values(memory.states[idx])
            y = run.learner.targets(memory.rewards[idx], memory.next_states[idx],
                                    memory.dones[idx])
            taken = values[np.arange(len(idx)), memory.actions[idx]]
            q = float(values.max(axis=1).mean())
            td = float(np.mean((taken.astype(np.float64) - y) ** 2))
        out[f"q_{name}"], out[f"td_{name}"] = q, td
    return {k: out[k] for k in DIAG_COLUMNS}


def evaluate(run: DQNRun, record: RunRecord, finished: bool) -> None:
    """A learning-curve row for the greedy policy (with :func:`q_diagnostics`), best/last
    checkpoints and resume.pt."""
    flush_rewards(run)
    record.evaluate(run.greedy, run.learner.online.state_dict(), run.frame,
                    run.stream.episode - 1, run.stats, finished, rng=run.rng,
                    counters=run.counters(), state=run.state_dict(),
                    extra={"epsilon": epsilon(run.frame, run.c),
                           "lr": learning_rate(run.frame, run.c), **q_diagnostics(run)})


def train(env_fn: EnvFn, config: DQNConfig, seed: int, out_dir: Path, *,
          reward_fn: RewardFn | None = None, human: HumanData | None = None,
          resume: bool = False, expert_fn: ExpertFn = rule_expert) -> dict:
    """Train one DQN/WDQN run; writes curve.tsv, best.pt, last.pt, resume.pt under ``out_dir``.

    ``reward_fn(states, actions)`` is added to the env reward (and to the expert rewards);
    ``human`` is required for the warm-start variants with ``expert_source="corpus"``; with
    ``"rule"``, ``expert_fn(env)`` is the expert that plays the episodes (default: the rule
    policy of a MultiWOZ env). Returns a summary (best and last evaluation).
    """
    c = config
    c.validate()
    if c.warm_start != "none" and c.expert_source == "corpus" and human is None:
        raise DpwaError(f"dqn warm_start={c.warm_start!r}: needs human transitions")
    configure_torch(c.threads)
    stream = EpisodeStream(env_fn(seed), seed)
    eval_env = env_fn(0)
    if human is not None:
        human.check_dims(*space_dims(stream.env))
    record = RunRecord(out_dir, "dqn", c, {
        "seed": seed, "shaped": reward_fn is not None,
        "human": human.fingerprint() if c.warm_start != "none" and c.expert_source == "corpus"
        else None}, eval_env)
    rule_env = env_fn(seed) if c.warm_start != "none" and c.expert_source == "rule" else None
    run = new_run(c, stream, seed, human, reward_fn, rule_env, expert_fn)

    saved = record.resume() if resume else None
    if saved is not None and saved["finished"]:
        return saved["summary"]
    if saved is not None:
        run.load_state_dict(saved)
    else:
        stream.reset()
        evaluate(run, record, finished=False)  # the untrained policy: the curve's first row

    while run.frame < c.max_frames:
        env_step(run)
        if run.frame % c.train_every == 0:
            flush_rewards(run)
            if len(run.replay) > c.train_start:
                train_round(run)
        if run.frame % c.target_update_every == 0:
            run.learner.sync_target()
        if run.frame % c.eval_every == 0 or run.frame == c.max_frames:
            evaluate(run, record, finished=run.frame == c.max_frames)
    return record.summary(run.frame)
