"""DQN, WDQN and WDQN-keep (Li et al. 2020 §4.3; ConvLab ``rule_dqn`` settings, REFERENCE §6.4).

Plain target-network DQN: y = r + γ(1 − done) max_a Q_target(s', a), MSE (or Huber) on Q(s, a),
with r = r_Human + ``reward_fn(s, a)`` (log D of a frozen learned reward model, or nothing).
WDQN (``warm_start="remove"``) also samples human transitions from an expert buffer, with a share
of each batch that decays linearly to zero; WDQN-keep (``"keep"``) samples them at a fixed share
throughout. The reference's rule-policy warm-up and 1:1 expert batches are not reproduced (it had
no gradual removal, see REFERENCE §6.4); the paper's description is.

Speed (one core; autograd alone would cost ~500 µs a step here): the loss only touches the 16
sampled actions' output rows, so the gradient is written by hand in numpy (checked against
autograd + torch.optim.Adam in tests) and Adam runs on one flat parameter tensor; targets for a
whole 500-iteration round come from one batched forward (the target net cannot change within a
round); acting uses a numpy forward on the same weights. The learned reward is added to stored
transitions in batches (D is frozen, so this equals recomputing it per sample). numpy's BLAS
should run single-threaded (``OPENBLAS_NUM_THREADS=1`` in the worker's environment).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from dpwa_cli.agents.buffers import HumanData, ReplayBuffer
from dpwa_cli.agents.evaluation import EnvFn, EpisodeStream, RewardFn, RunningMeans, space_dims
from dpwa_cli.agents.loop import RunRecord
from dpwa_cli.agents.networks import init_linear_, numpy_forward
from dpwa_cli.errors import DpwaError
from dpwa_cli.seeding import configure_torch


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
    human_turn_reward: float = -1.0  # r_Human of a human turn (match the env's per-turn reward)
    human_final_reward: float = 80.0  # r_Human of a human dialogue's last turn (a success)
    threads: int = 1  # torch intra-op threads

    def validate(self) -> None:
        checks = {
            "warm_start": self.warm_start in ("none", "remove", "keep"),
            "loss": self.loss in ("mse", "huber"),
            "expert_share": 0.0 <= self.expert_share <= 1.0,
            "gamma": 0.0 <= self.gamma <= 1.0,
            "train_every": 0 < self.train_every <= self.replay_size,  # learned rewards pend
        }
        for name in ("hidden", "batch_size", "replay_size", "train_iterations",
                     "target_update_every", "max_frames", "eval_every", "eval_episodes",
                     "lr_decay_step", "expert_decay_frames", "threads"):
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


class FlatMLP:
    """The state_dim -> hidden -> n_actions Q-network; its parameters are numpy views into one
    flat float32 tensor (so Adam updates them all with a few torch ops).

    The first layer is stored input-major (``w1t`` = W1^T, 392 x hidden), the layout the forward
    multiplies with. The state_dict uses nn.Linear's layout.
    """

    def __init__(self, dims: tuple[int, int], hidden: int, generator: torch.Generator | None = None):
        state_dim, n_actions = dims
        shapes = [(state_dim, hidden), (hidden,), (n_actions, hidden), (n_actions,)]
        self.flat = torch.zeros(sum(math.prod(s) for s in shapes))
        w1t, b1, w2, b2 = _views(self.flat, shapes)
        if generator is not None:
            w1 = torch.empty(hidden, state_dim)
            init_linear_(w1, b1, generator)
            w1t.copy_(w1.T)
            init_linear_(w2, b2, generator)
        self.w1t, self.b1, self.w2, self.b2 = (t.numpy() for t in (w1t, b1, w2, b2))
        self.numpy = [(self.w1t, self.b1), (self.w2.T, self.b2)]  # for numpy_forward

    def q_values(self, x: np.ndarray) -> np.ndarray:
        return numpy_forward(self.numpy, x)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """``nn.Sequential(Linear, ReLU, Linear)`` keys, loadable by networks.policy_net."""
        return {"0.weight": torch.from_numpy(self.w1t.T.copy()),
                "0.bias": torch.from_numpy(self.b1.copy()),
                "2.weight": torch.from_numpy(self.w2.copy()),
                "2.bias": torch.from_numpy(self.b2.copy())}


def _views(flat: torch.Tensor, shapes) -> list[torch.Tensor]:
    out, offset = [], 0
    for shape in shapes:
        n = math.prod(shape)
        out.append(flat[offset:offset + n].view(shape))
        offset += n
    return out


class QLearner:
    """Online and target networks with a hand-written DQN gradient (numpy: ~25% faster than the
    same ops in torch for 16-row batches) and torch.optim.Adam's update (torch kernels)."""

    def __init__(self, c: DQNConfig, dims: tuple[int, int], generator: torch.Generator):
        self.c = c
        self.online = FlatMLP(dims, c.hidden, generator)
        self.target = FlatMLP(dims, c.hidden)
        self.target.flat.copy_(self.online.flat)
        self.grad = torch.zeros_like(self.online.flat)
        net = self.online
        self.gw1t, self.gb1, self.gw2, self.gb2 = (t.numpy() for t in _views(
            self.grad, [net.w1t.shape, net.b1.shape, net.w2.shape, net.b2.shape]))
        self.grad_out = self.grad.numpy()[net.w1t.size + net.b1.size:]  # gw2 and gb2
        self.h = np.zeros((c.batch_size, c.hidden), np.float32)
        self.m = torch.zeros_like(self.grad)  # Adam first moment
        self.v = torch.zeros_like(self.grad)  # Adam second moment
        self.denom = torch.empty_like(self.grad)
        self.v_np, self.denom_np = self.v.numpy(), self.denom.numpy()
        self.adam_steps = 0

    def targets(self, rewards: np.ndarray, next_states: np.ndarray,
                dones: np.ndarray) -> np.ndarray:
        q_next = self.target.q_values(next_states).max(axis=1)
        return rewards + np.float32(self.c.gamma) * (1.0 - dones) * q_next

    def step(self, x: np.ndarray, a: np.ndarray, y: np.ndarray, lr: float) -> float:
        """One Adam step on mean loss(Q(x, a), y) for float32 states ``x`` (B, state_dim);
        returns the loss before the step."""
        net, h, n = self.online, self.h[:len(y)], len(y)
        np.matmul(x, net.w1t, out=h)
        np.add(h, net.b1, out=h)
        np.maximum(h, 0.0, out=h)
        w2_a = net.w2[a]  # (B, hidden) copy: only the taken actions' output rows get gradient
        err = np.einsum("ij,ij->i", h, w2_a)
        err += net.b2[a] - y
        if self.c.loss == "mse":
            dq = err * np.float32(2.0 / n)
            loss = float(err @ err) / n
        else:
            delta = self.c.huber_delta
            dq = np.clip(err, -delta, delta) / np.float32(n)
            abs_err = np.abs(err)
            loss = float(np.where(abs_err < delta, 0.5 * err * err,
                                  delta * (abs_err - 0.5 * delta)).mean())
        self.grad_out.fill(0.0)
        np.add.at(self.gw2, a, h * dq[:, None])  # add.at: an action may repeat in the batch
        np.add.at(self.gb2, a, dq)
        dh = w2_a
        dh *= dq[:, None]
        dh *= h > 0
        np.matmul(x.T, dh, out=self.gw1t)
        dh.sum(axis=0, out=self.gb1)
        self._adam(lr)
        return loss

    def _adam(self, lr: float, betas=(0.9, 0.999), eps: float = 1e-8) -> None:
        """torch.optim.Adam's update (no weight decay) on the flat parameters, with its bias
        corrections folded into two scalars: lr/b1 * m / (sqrt(v)/sqrt(b2) + eps) equals
        (lr sqrt(b2)/b1) * m / (sqrt(v) + eps sqrt(b2))."""
        self.adam_steps += 1
        self.m.lerp_(self.grad, 1.0 - betas[0])
        self.v.mul_(betas[1]).addcmul_(self.grad, self.grad, value=1.0 - betas[1])
        bias1 = 1.0 - betas[0] ** self.adam_steps
        bias2_sqrt = (1.0 - betas[1] ** self.adam_steps) ** 0.5
        np.sqrt(self.v_np, out=self.denom_np)  # numpy: torch's sqrt is ~10x slower on zeros
        self.denom.add_(eps * bias2_sqrt)
        self.online.flat.addcdiv_(self.m, self.denom, value=-lr * bias2_sqrt / bias1)

    def sync_target(self) -> None:
        self.target.flat.copy_(self.online.flat)

    def state_dict(self) -> dict:
        return {"online": self.online.flat.clone(), "target": self.target.flat.clone(),
                "m": self.m.clone(), "v": self.v.clone(), "adam_steps": self.adam_steps}

    def load_state_dict(self, d: dict) -> None:
        for name, t in (("online", self.online.flat), ("target", self.target.flat),
                        ("m", self.m), ("v", self.v)):
            t.copy_(d[name])
        self.adam_steps = int(d["adam_steps"])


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


def train(env_fn: EnvFn, config: DQNConfig, seed: int, out_dir: Path, *,
          reward_fn: RewardFn | None = None, human: HumanData | None = None,
          resume: bool = False) -> dict:
    """Train one DQN/WDQN run; writes curve.tsv, best.pt, last.pt, resume.pt under ``out_dir``.

    ``reward_fn(states, actions)`` is added to the env reward (and to the human rewards); ``human``
    is required for the warm-start variants. Returns a summary (best and last evaluation).
    """
    c = config
    c.validate()
    if c.warm_start != "none" and human is None:
        raise DpwaError(f"dqn warm_start={c.warm_start!r}: needs human transitions")
    configure_torch(c.threads)
    stream = EpisodeStream(env_fn(seed), seed)
    eval_env = env_fn(0)
    state_dim, n_actions = dims = space_dims(stream.env)
    if human is not None:
        human.check_dims(state_dim, n_actions)
    record = RunRecord(out_dir, "dqn", c, {
        "seed": seed, "shaped": reward_fn is not None,
        "human": human.fingerprint() if c.warm_start != "none" else None}, eval_env)

    # --- seeding: everything random below comes from these two generators -------------------
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x64716E,)))
    learner = QLearner(c, dims, torch.Generator().manual_seed(seed))
    replay = ReplayBuffer(c.replay_size, state_dim)
    expert = None
    if c.warm_start != "none":
        expert = ReplayBuffer(len(human), state_dim)
        expert.fill(human.states, human.actions,
                    human.rewards(c.human_turn_reward, c.human_final_reward, reward_fn),
                    human.next_states, human.dones)
    stats = RunningMeans(["train_return", "train_success", "train_bonus", "loss", "expert_share"])
    frame, ep_return = 0, 0.0
    unshaped: list[int] = []  # replay slots still waiting for reward_fn

    saved = record.resume() if resume else None
    if saved is not None and saved["finished"]:
        return saved["summary"]
    if saved is not None:
        rng.bit_generator.state = saved["rng"]
        learner.load_state_dict(saved["learner"])
        replay.load_state_dict(saved["replay"])
        stream.load_state_dict(saved["stream"])
        frame, ep_return = saved["frame"], saved["ep_return"]
    else:
        stream.reset()

    def act(obs: np.ndarray, eps: float) -> int:
        if eps > 0.0 and rng.random() < eps:
            return int(rng.integers(n_actions))
        return int(numpy_forward(learner.online.numpy, obs).argmax())

    def flush_rewards() -> None:
        if reward_fn is not None and unshaped:
            idx = np.asarray(unshaped)
            bonus = np.asarray(reward_fn(replay.states[idx], replay.actions[idx]), np.float32)
            replay.rewards[idx] += bonus
            stats.add("train_bonus", bonus.sum(), len(idx))
            unshaped.clear()

    def train_round() -> None:
        share = expert_share(frame, c)
        batch, got = _sample(rng, c.train_iterations * c.batch_size, replay, expert, share)
        shape = (c.train_iterations, c.batch_size)
        x = batch["states"].astype(np.float32).reshape(*shape, state_dim)
        a = batch["actions"].reshape(shape)
        y = learner.targets(batch["rewards"], batch["next_states"], batch["dones"]).reshape(shape)
        lr = learning_rate(frame, c)
        losses = [learner.step(x[i], a[i], y[i], lr) for i in range(c.train_iterations)]
        stats.add("loss", float(np.mean(losses)))
        stats.add("expert_share", got)

    def evaluate_and_save(finished: bool) -> None:
        flush_rewards()
        record.evaluate(
            lambda obs: act(obs, 0.0), learner.online.state_dict(), frame, stream.episode - 1,
            stats, finished, rng=rng, counters={"ep_return": ep_return},
            state={"learner": learner.state_dict(), "replay": replay.state_dict(),
                   "stream": stream.state_dict()},
            extra={"epsilon": epsilon(frame, c), "lr": learning_rate(frame, c)})

    if saved is None:
        evaluate_and_save(finished=False)  # the untrained policy: the curve's first row
    while frame < c.max_frames:
        state = stream.obs
        action = act(state, epsilon(frame, c))
        next_state, reward, done, info = stream.step(action)
        frame += 1
        slot = replay.add(state, action, reward, next_state, done)
        if reward_fn is not None:
            unshaped.append(slot)
        ep_return += reward
        if done:
            stats.add("train_return", ep_return)
            if info.get("success") is not None:
                stats.add("train_success", float(info["success"]))
            ep_return = 0.0
            stream.reset()
        if frame % c.train_every == 0:
            flush_rewards()
            if len(replay) > c.train_start:
                train_round()
        if frame % c.target_update_every == 0:
            learner.sync_target()
        if frame % c.eval_every == 0 or frame == c.max_frames:
            evaluate_and_save(finished=frame == c.max_frames)
    return record.summary(frame)
