"""The compiled DQN learner trains what the previous numpy/torch learner trained.

Both learn from the same seed on the same batches of real simulator states (the tiny world's
392-bit encoder), with the DQN recipe: targets from the learner's own target net, synced after
every 500-step round. Float32 sums in another order differ in the last bit, and Adam divides
each gradient by its own running scale, so rounding-level differences grow: a 1-ulp change of
the previous learner's initial weights moves that learner itself by about 2 % (relative weight
norm) after 3,000-4,000 steps (measured, docs/fast-learner.md). So the test asks for agreement to 1e-4
after the first round, and after 2,000 steps for what that growth allows: weights within 5 %
(relative norm), Q-values within 1 % of their scale, and the same greedy action on 95 % of the
states. The last test checks what the kernel guarantees on any machine: each of its code paths
gives the same bits.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from dpwa_cli.agents import kernel as compiled
from dpwa_cli.agents import qlearner
from dpwa_cli.agents.qlearner import QLearner
from dpwa_cli.sim.env import MultiWozEnv
from tests.fixtures.tiny_world import tiny_resources

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _previous():
    spec = importlib.util.spec_from_file_location("previous_learners",
                                                  BENCHMARKS / "previous_learners.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.PreviousQLearner


@pytest.fixture(scope="module")
def transitions():
    """4,000 random-policy transitions of the tiny world: (s, a, r, s', done)."""
    env = MultiWozEnv(resources=tiny_resources(goal_model=True))
    rng = np.random.default_rng(0)
    rows, episode = [], 0
    obs, _ = env.reset(seed=episode)
    while len(rows) < 4000:
        a = int(rng.integers(env.action_space.n))
        nxt, r, term, trunc, _ = env.step(a)
        rows.append((obs.copy(), a, r, nxt.copy(), term or trunc))
        obs = nxt
        if term or trunc:
            episode += 1
            obs, _ = env.reset(seed=episode)
    s, a, r, s2, d = (np.asarray(col) for col in zip(*rows, strict=True))
    return (392, env.action_space.n), s, a, r.astype(np.float32), s2, d.astype(np.float32)


def _train(learner, transitions, rounds: int):
    _, s, a, r, s2, d = transitions
    rng = np.random.default_rng(1)
    for _ in range(rounds):
        idx = rng.integers(0, len(s), 500 * 16)
        y = np.asarray(learner.targets(r[idx], s2[idx], d[idx]), np.float32)
        learner.train_round(s[idx], a[idx], y, 16, 1e-3)
        learner.sync_target()
    return learner


def _pair(transitions, rounds: int):
    dims = transitions[0]
    return [_train(cls(dims, 100, 0.9, None, torch.Generator().manual_seed(0)), transitions,
                   rounds) for cls in (_previous(), QLearner)]


def _rel(new, old) -> float:
    return float((new.online.flat - old.online.flat).norm() / old.online.flat.norm())


def test_first_round_matches_the_previous_learner(transitions) -> None:
    old, new = _pair(transitions, 1)
    assert _rel(new, old) < 1e-4
    assert new.adam_steps == old.adam_steps == 500


def test_2000_steps_match_the_previous_learner_to_float32_growth(transitions) -> None:
    old, new = _pair(transitions, 4)
    states = transitions[1][:1000]
    q_old, q_new = old.online.q_values(states), new.online.q_values(states)
    assert _rel(new, old) < 0.05
    assert np.abs(q_new - q_old).max() < 0.01 * np.abs(q_old).max()
    assert np.mean(q_new.argmax(axis=1) == q_old.argmax(axis=1)) >= 0.95


def test_same_seed_same_bits(transitions) -> None:
    dims = transitions[0]
    a, b = (_train(QLearner(dims, 100, 0.9, None, torch.Generator().manual_seed(0)), transitions,
                   2) for _ in range(2))
    for name in ("online", "target", "m", "v"):
        assert torch.equal(a.state_dict()[name], b.state_dict()[name])


def _run_on(module, monkeypatch, transitions) -> list[np.ndarray]:
    """Every number the kernel computes, on code path ``module``: two DQN training rounds (Huber
    loss), Q-values and greedy actions of 200 states, and 20 Adam and RMSprop steps."""
    monkeypatch.setattr(qlearner, "kernel", lambda: module)
    dims, s = transitions[0], transitions[1]
    learner = _train(QLearner(dims, 100, 0.9, 1.0, torch.Generator().manual_seed(0)),
                     transitions, 2)
    out = [learner.online.flat_np.copy(), learner.m_np.copy(), learner.v_np.copy(),
           learner.online.q_values(s[:200]),
           np.array([learner.online.greedy(x) for x in s[:200]])]
    rng = np.random.default_rng(2)
    p, m, v, sq = (rng.standard_normal(1003).astype(np.float32) ** k for k in (1, 1, 2, 2))
    for step in range(1, 21):
        g = rng.standard_normal(1003).astype(np.float32)
        module.adam(p, g, m, v, (1e-3, 0.9, 0.999, 1e-8, float(step)))
        module.rmsprop(p, g, sq, (1e-3, 0.99, 1e-8))
    return [*out, p, m, v, sq]


def test_every_code_path_gives_the_same_bits(transitions, monkeypatch) -> None:
    """The kernel's hot loops are built for AVX-512, AVX2 and the baseline (target_clones picks
    one at load); each path, built alone and forced in turn, gives the bits of the default build
    (what the code guarantees: no FMA contraction, no reassociation, sums in a fixed order)."""
    default = compiled.load()
    assert default.code_path() == default.paths()[0]
    reference = _run_on(default, monkeypatch, transitions)
    for path in default.paths():
        forced = compiled.load(path)
        assert forced.code_path() == path
        for ours, theirs in zip(_run_on(forced, monkeypatch, transitions), reference, strict=True):
            assert ours.tobytes() == theirs.tobytes(), path
