"""Transition storage: the DQN replay ring and the human (expert) transitions from the train table.

States are 0/1 vectors (392 bits) kept as uint8 in memory and bit-packed in checkpoints
(49 bytes a state), so a full 50,000-transition replay costs ~5 MB on disk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from dpwa_cli.checkpoints import fingerprint
from dpwa_cli.errors import DpwaError


@dataclass(frozen=True)
class HumanData:
    """Human system turns as transitions: (s, a, s', done); ``done`` marks a dialogue's last turn."""

    states: np.ndarray  # (N, 392) uint8 0/1
    actions: np.ndarray  # (N,) int64 action ids
    next_states: np.ndarray  # (N, 392) uint8 0/1 (ignored where done)
    dones: np.ndarray  # (N,) bool

    @classmethod
    def from_arrays(cls, states, actions, next_states, dones, source: str = "human data"):
        """Validate and convert; DpwaError naming ``source`` on bad shapes or values."""
        states = _states(states, f"{source}: states")
        next_states = _states(next_states, f"{source}: next_states")
        actions = _actions(actions, f"{source}: actions")
        dones = np.asarray(dones).astype(bool)
        n = len(states)
        if n == 0:
            raise DpwaError(f"{source}: expected at least one transition")
        for name, arr in (("actions", actions), ("next_states", next_states), ("dones", dones)):
            if len(arr) != n:
                raise DpwaError(f"{source}: {name} has {len(arr)} rows, states has {n}")
        if next_states.shape[1] != states.shape[1]:
            raise DpwaError(f"{source}: next_states and states differ in width")
        return cls(states, actions, next_states, dones)

    def check_dims(self, state_dim: int, n_actions: int, source: str = "human data") -> None:
        """DpwaError unless the states are ``state_dim`` wide and actions < ``n_actions``."""
        if self.states.shape[1] != state_dim or self.actions.max() >= n_actions:
            raise DpwaError(f"{source}: states of width {self.states.shape[1]} and actions up to "
                            f"{self.actions.max()} do not fit the env ({state_dim} bits, "
                            f"{n_actions} actions)")

    def __len__(self) -> int:
        return len(self.states)

    def rewards(self, turn_reward: float, final_reward: float, reward_fn=None) -> np.ndarray:
        """r_Human for human turns (they count as successful dialogues) plus ``reward_fn`` if given."""
        r = np.where(self.dones, final_reward, turn_reward).astype(np.float32)
        if reward_fn is not None:
            r += np.asarray(reward_fn(self.states, self.actions), dtype=np.float32)
        return r

    def fingerprint(self) -> str:
        """A short :func:`dpwa_cli.checkpoints.fingerprint` of the four arrays, stored in resume
        checkpoints to refuse resuming on different data."""
        return fingerprint({}, (self.states, self.actions, self.next_states, self.dones))[:16]


def _states(x, what: str) -> np.ndarray:
    x = np.asarray(x)
    if x.ndim != 2:
        raise DpwaError(f"{what}: expected shape (N, state_dim), got {x.shape}")
    if x.size and (x.min() < 0 or x.max() > 1):
        raise DpwaError(f"{what}: expected 0/1 bits")
    return np.ascontiguousarray(x, dtype=np.uint8)


def _actions(x, what: str) -> np.ndarray:
    x = np.asarray(x)
    if x.ndim != 1 or (x.size and x.min() < 0):
        raise DpwaError(f"{what}: expected a 1-d array of non-negative action ids")
    return x.astype(np.int64)


def validate_pairs(states, actions, source: str) -> tuple[np.ndarray, np.ndarray]:
    """(states uint8 (N,392), actions int64 (N,)) or DpwaError naming ``source``."""
    states, actions = _states(states, f"{source}: states"), _actions(actions, f"{source}: actions")
    if len(states) != len(actions):
        raise DpwaError(f"{source}: {len(states)} states but {len(actions)} actions")
    return states, actions


class ReplayBuffer:
    """A fixed-capacity ring of transitions in preallocated numpy arrays (oldest overwritten)."""

    def __init__(self, capacity: int, state_dim: int):
        self.capacity = capacity
        self.states = np.zeros((capacity, state_dim), np.uint8)
        self.actions = np.zeros(capacity, np.int64)
        self.rewards = np.zeros(capacity, np.float32)
        self.next_states = np.zeros((capacity, state_dim), np.uint8)
        self.dones = np.zeros(capacity, np.float32)  # float: used as (1 - done) in targets
        self.size = 0
        self.head = 0  # next slot to write

    def __len__(self) -> int:
        return self.size

    def add(self, state, action: int, reward: float, next_state, done: bool) -> int:
        """Store one transition; returns its slot (to add a learned reward to it later)."""
        i = self.head
        self.states[i] = state
        self.actions[i] = action
        self.rewards[i] = reward
        self.next_states[i] = next_state
        self.dones[i] = done
        self.head = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return i

    def fill(self, states, actions, rewards, next_states, dones) -> None:
        """Load a whole batch at once (the human expert buffer); must fit the capacity."""
        n = len(states)
        self.states[:n], self.actions[:n], self.rewards[:n] = states, actions, rewards
        self.next_states[:n], self.dones[:n] = next_states, dones
        self.size, self.head = n, n % self.capacity

    def state_dict(self) -> dict:
        n = self.size
        return {
            "capacity": self.capacity,
            "head": self.head,
            "states": torch.from_numpy(np.packbits(self.states[:n], axis=1)),
            "actions": torch.from_numpy(self.actions[:n].copy()),
            "rewards": torch.from_numpy(self.rewards[:n].copy()),
            "next_states": torch.from_numpy(np.packbits(self.next_states[:n], axis=1)),
            "dones": torch.from_numpy(self.dones[:n].copy()),
        }

    def load_state_dict(self, d: dict) -> None:
        if d["capacity"] != self.capacity:
            raise ValueError(f"replay capacity {d['capacity']} != {self.capacity}")
        n, width = len(d["actions"]), self.states.shape[1]
        self.states[:n] = np.unpackbits(d["states"].numpy(), axis=1, count=width)
        self.next_states[:n] = np.unpackbits(d["next_states"].numpy(), axis=1, count=width)
        self.actions[:n], self.rewards[:n] = d["actions"].numpy(), d["rewards"].numpy()
        self.dones[:n] = d["dones"].numpy()
        self.size, self.head = n, int(d["head"])
