"""The DQN family's Q-network and learner: one flat float32 parameter vector and a compiled kernel
(``_qkernel.c``) that runs a whole training round of Adam steps in one call.

The loss touches only the sampled actions' output rows and the set bits' first-layer rows, so
the kernel writes the gradient by hand and fuses torch.optim.Adam's update (no weight decay) into
one pass over the parameters; a round's targets come from one batched forward, because the
target net cannot change within a round. docs/fast-learner.md gives the measured costs and why
the numbers agree with the previous numpy/torch learner only to float32 rounding.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from dpwa_cli.agents import kernel as compiled
from dpwa_cli.agents.networks import init_linear_

ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


def kernel():
    """The compiled kernel module, built from its source on first use (agents/kernel.py), or a
    one-line DpwaError saying why it cannot be."""
    return compiled.load()


def _views(flat: torch.Tensor, shapes) -> list[torch.Tensor]:
    out, offset = [], 0
    for shape in shapes:
        n = math.prod(shape)
        out.append(flat[offset:offset + n].view(shape))
        offset += n
    return out


def as_state(obs) -> np.ndarray:
    """One observation as the kernel's contiguous uint8 row (a no-op for the env's own)."""
    if isinstance(obs, np.ndarray) and obs.dtype == np.uint8 and obs.flags.c_contiguous:
        return obs
    return np.ascontiguousarray(obs, dtype=np.uint8)


class FlatMLP:
    """The state_dim -> hidden -> n_actions Q-network; its parameters are numpy views into one
    flat float32 tensor, in the order W1^T (input-major), b1, W2, b2. The state_dict uses
    nn.Linear's layout."""

    def __init__(self, dims: tuple[int, int], hidden: int, generator: torch.Generator | None = None):
        state_dim, n_actions = dims
        self.dims = (state_dim, hidden, n_actions)
        shapes = [(state_dim, hidden), (hidden,), (n_actions, hidden), (n_actions,)]
        self.flat = torch.zeros(sum(math.prod(s) for s in shapes))
        w1t, b1, w2, b2 = _views(self.flat, shapes)
        if generator is not None:
            w1 = torch.empty(hidden, state_dim)
            init_linear_(w1, b1, generator)
            w1t.copy_(w1.T)
            init_linear_(w2, b2, generator)
        self.flat_np = self.flat.numpy()
        self.w1t, self.b1, self.w2, self.b2 = (t.numpy() for t in (w1t, b1, w2, b2))

    def greedy(self, obs) -> int:
        """argmax_a Q(obs, a) for one 0/1 state (the first of equal maxima)."""
        return kernel().greedy(self.flat_np, as_state(obs), self.dims)

    def q_values(self, states: np.ndarray) -> np.ndarray:
        """Q(s, ·) for uint8 state rows (N, state_dim): sparse first layer, BLAS second."""
        states = np.ascontiguousarray(states, dtype=np.uint8)
        h = np.empty((len(states), self.dims[1]), np.float32)
        kernel().hidden(self.flat_np, states, h, self.dims)
        q = h @ self.w2.T
        q += self.b2
        return q

    def state_dict(self) -> dict[str, torch.Tensor]:
        """``nn.Sequential(Linear, ReLU, Linear)`` keys, loadable by networks.policy_net."""
        return {"0.weight": torch.from_numpy(self.w1t.T.copy()),
                "0.bias": torch.from_numpy(self.b1.copy()),
                "2.weight": torch.from_numpy(self.w2.copy()),
                "2.bias": torch.from_numpy(self.b2.copy())}


class QLearner:
    """Online and target networks and Adam's moments, trained a round at a time by the kernel."""

    def __init__(self, dims: tuple[int, int], hidden: int, gamma: float, huber_delta: float | None,
                 generator: torch.Generator):
        """``huber_delta`` None: the MSE loss; else the Huber loss with that delta."""
        self.gamma, self.huber = gamma, -1.0 if huber_delta is None else float(huber_delta)
        self.online = FlatMLP(dims, hidden, generator)
        self.target = FlatMLP(dims, hidden)
        self.target.flat.copy_(self.online.flat)
        self.grad = np.zeros_like(self.online.flat_np)  # kept zero between steps by the kernel
        self.m = torch.zeros_like(self.online.flat)  # Adam first moment
        self.v = torch.zeros_like(self.online.flat)  # Adam second moment
        self.m_np, self.v_np = self.m.numpy(), self.v.numpy()
        self.adam_steps = 0

    def targets(self, rewards: np.ndarray, next_states: np.ndarray,
                dones: np.ndarray) -> np.ndarray:
        """y = r + γ (1 − done) max_a Q_target(s', a), float32."""
        q_next = self.target.q_values(next_states).max(axis=1)
        y = rewards + np.float32(self.gamma) * (1.0 - dones) * q_next
        return np.ascontiguousarray(y, dtype=np.float32)

    def train_round(self, states: np.ndarray, actions: np.ndarray, targets: np.ndarray,
                    batch_size: int, lr: float) -> float:
        """``len(targets) // batch_size`` consecutive Adam steps, step i on rows
        [i·batch, (i+1)·batch) of uint8 ``states``; returns the mean of the steps' losses
        (each taken before its step)."""
        n_steps = len(targets) // batch_size
        losses = np.empty(n_steps)
        state_dim, hidden, n_actions = self.online.dims
        self.adam_steps = kernel().train_round(
            self.online.flat_np, self.grad, self.m_np, self.v_np,
            np.ascontiguousarray(states, dtype=np.uint8),
            np.ascontiguousarray(actions, dtype=np.int64),
            np.ascontiguousarray(targets, dtype=np.float32), losses,
            (state_dim, hidden, n_actions, batch_size),
            (lr, *ADAM_BETAS, ADAM_EPS, self.adam_steps), self.huber)
        return float(losses.mean())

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
