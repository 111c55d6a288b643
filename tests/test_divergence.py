"""WDQN-keep's divergence in plain sight (issue 25): every DQN-family curve records the TD loss
and the mean max_a Q on the agent's own and the expert memory's states, the report flags a curve
*diverged* when that Q exceeds the largest return a dialogue can earn, the expert memory can be
rule-policy episodes batched as the paper's code does, and none of it changes what the existing
pairs train."""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dpwa_cli.agents import dqn
from dpwa_cli.agents.buffers import HumanData, ReplayBuffer
from dpwa_cli.agents.rule_expert import RuleExpert, rule_expert, rule_memory
from dpwa_cli.errors import DpwaError
from dpwa_cli.report import aggregate, flags
from dpwa_cli.report.flags import DIVERGED, RETURN_BOUND, curve_flags
from tests.fixtures.toy import DQN_TOY, SMALL_DQN, ToyDialogue, toy_env, toy_human, toy_log_d

DIAG = ("q_own", "q_expert", "td_own", "td_expert")

# sha256 of the policy files (and of the curve without the new columns) of these runs, recorded
# from the code before issue 25 (commit 05fa7e2) on the toy world: the existing pairs must train
# exactly as before, only their curves gain columns
BEFORE = {
    "dqn-human/best.pt":
        "0d748b3bbe6bfd15ee752450252e8e0743f90a3e96dc717294a9306541ed2262",
    "dqn-human/last.pt":
        "f5681f889d785ed476dec3eec31f10f5f92dbe81622099a9a59d04acc9ffcbb5",
    "dqn-human/curve.tsv":
        "125b124ed940d57da2f8455d5e631f882e42127ddeea3316c94e7504ff231f84",
    "dqn-learned/best.pt":
        "14df9ea8f00bac49695a981c787c9c6519d6a2fdc01fac7b3f55518605e9b89b",
    "dqn-learned/last.pt":
        "14df9ea8f00bac49695a981c787c9c6519d6a2fdc01fac7b3f55518605e9b89b",
    "dqn-learned/curve.tsv":
        "f13b041f0702174256799c179c832178f56791cb3956c7b4e609c85d105be010",
    "wdqn-learned/best.pt":
        "8fb6e54c917a04a94e63a9168918acf8cf61969365a52964e03aea943333e04a",
    "wdqn-learned/last.pt":
        "8fb6e54c917a04a94e63a9168918acf8cf61969365a52964e03aea943333e04a",
    "wdqn-learned/curve.tsv":
        "86526224ddfde8bfc6102ecdd3f52425c38208fec1eaffe9834a58ec83116eac",
    "wdqn-keep-human/best.pt":
        "03981ce734841f0255f163f0dabb20f821cb7207c6223c25590a0ae016180f0d",
    "wdqn-keep-human/last.pt":
        "ef565db828f0e71a7d9d32afd62011ff063c725a60a444939b64bf3d7ff5c7ac",
    "wdqn-keep-human/curve.tsv":
        "801c5a20081015a981edd0da15ce3e6b8151e2c35b7dfbccce964e3b64612106",
    "wdqn-keep-huber/best.pt":
        "b972332b4060d0b5a509aa7437c3b91145e0808c3c17812cebaf6778e5ff86bc",
    "wdqn-keep-huber/last.pt":
        "b816eba4638d4121b172cf63a1f8aa91976991d020adf464a829f52f1a66d2f7",
    "wdqn-keep-huber/curve.tsv":
        "b2b08f83ca3546d4405e42aef9bfc5436e1836272bb2f6c68be36ffdab6a943b",
    "tiny-dqn/best.pt":
        "0edce7197199a1c5cd2e3069507cf6200e43d7e0097caa6673d8b0314dd1d2b9",
    "tiny-dqn/last.pt":
        "72adae6e4e43ffc361bdc3346a50d775a7f0f5ec4dd4d4ca9c95f437a6b037a1",
}


#: the machine BEFORE was recorded on (pipeline.machine.describe())
# kernel_path too: an AMD EPYC with AVX-512 takes other kernels (ours and OpenBLAS's) than the
# AVX2 one the hashes were recorded on, and its bytes differ
RECORDED_ON = {"machine": "x86_64", "cpu": "AMD EPYC", "kernel_path": "avx2", "numpy": "2.4.6",
               "numpy_blas": "scipy-openblas 0.3.31.188.0"}


def _runs(tmp: Path) -> dict[str, Path]:
    """The recorded runs: DQN, WDQN and WDQN-keep on the toy dialogue (r_Human and a learned
    reward; MSE and Huber), and DQN on the tiny MultiWOZ world."""
    from dpwa_cli.sim.env import MultiWozEnv
    from tests.fixtures.tiny_world import tiny_resources

    human = toy_human()
    runs = {
        "dqn-human": (replace(SMALL_DQN, warm_start="none"), None),
        "dqn-learned": (replace(SMALL_DQN, warm_start="none"), toy_log_d),
        "wdqn-learned": (replace(SMALL_DQN, warm_start="remove", expert_decay_frames=600),
                         toy_log_d),
        "wdqn-keep-human": (SMALL_DQN, None),
        "wdqn-keep-huber": (replace(SMALL_DQN, loss="huber"), toy_log_d),
    }
    out = {}
    for name, (config, reward_fn) in runs.items():
        out[name] = tmp / name
        dqn.train(toy_env, config, 3, out[name], reward_fn=reward_fn,
                  human=human if config.warm_start != "none" else None)
    res = tiny_resources(goal_model=True)
    out["tiny-dqn"] = tmp / "tiny"
    dqn.train(lambda _s: MultiWozEnv(resources=res),
              replace(DQN_TOY, max_frames=300, eval_every=150, eval_episodes=4), 0, out["tiny-dqn"])
    return out


def _without_diagnostics(curve: Path) -> str:
    lines = curve.read_text().splitlines()
    keep = [i for i, c in enumerate(lines[0].split("\t")) if c not in DIAG]
    return "\n".join("\t".join(line.split("\t")[i] for i in keep) for line in lines) + "\n"


def _bytes_of(runs: dict[str, Path]) -> dict[str, bytes]:
    """Each run's policy files and its curve without the diagnostics' columns."""
    out = {}
    for name, run in runs.items():
        for file in ("best.pt", "last.pt"):
            out[f"{name}/{file}"] = (run / file).read_bytes()
        out[f"{name}/curve.tsv"] = _without_diagnostics(run / "curve.tsv").encode()
    return out


@pytest.mark.slow
def test_existing_pairs_train_exactly_as_before(tmp_path: Path, monkeypatch) -> None:
    """The diagnostics only read: the same runs with :func:`dqn.q_diagnostics` left out give the
    same policy bytes and the same curve columns, on whatever CPU the test runs."""
    measured = _runs(tmp_path / "with")
    for run in measured.values():
        header = (run / "curve.tsv").read_text().splitlines()[0].split("\t")
        assert {"loss", *DIAG} <= set(header), header  # every DQN-family curve: loss and Q
    monkeypatch.setattr(dqn, "q_diagnostics", lambda run: dict.fromkeys(DIAG))
    unmeasured = _runs(tmp_path / "without")
    with_bytes, without_bytes = _bytes_of(measured), _bytes_of(unmeasured)
    for key, data in with_bytes.items():
        assert data == without_bytes[key], f"{key}: the diagnostics changed what was trained"
    # and the bytes of the code before issue 25, where they were recorded: numpy's matrix
    # products (the TD targets) round differently on another CPU or BLAS (docs/reference.md,
    # "Across machines"), so elsewhere only the comparison above applies
    from dpwa_cli.pipeline.machine import describe

    here = describe()
    if {k: here.get(k) for k in RECORDED_ON} != RECORDED_ON:
        pytest.skip(f"the pre-issue-25 hashes were recorded on {RECORDED_ON}, not {here}")
    for key, data in with_bytes.items():
        if key in BEFORE:
            assert hashlib.sha256(data).hexdigest() == BEFORE[key], f"{key} changed"


# ----------------------------------------------------------------------------- the flag
def _curve(q_own, q_expert=None, step=10_000):
    return [{"frames": i * step, "success_mean": 0.5, "success_std": 0.05, "seeds": 8,
             "q_own_mean": q, "q_expert_mean": None if q_expert is None else q_expert[i]}
            for i, q in enumerate(q_own)]


def test_diverged_flag_on_constructed_curves() -> None:
    stable = [0.0, 20.0, 45.0, 60.0, 62.0, 61.0]
    assert DIVERGED not in curve_flags(_curve(stable))
    # the WDQN-keep shape: the TD targets bootstrap through next states nothing corrects
    assert DIVERGED in curve_flags(_curve([0.0, 30.0, 60.0, 150.0, 320.0, 900.0]))
    # the expert memory's states alone run away
    assert DIVERGED in curve_flags(_curve(stable, [0.0, 40.0, 90.0, 300.0, 970.0, 4700.0]))
    assert DIVERGED not in curve_flags(_curve(stable, [0.0, 40.0, 70.0, 79.0, 80.0, 75.0]))
    # an early overshoot that comes back below the bound (as WDQN's first 20k frames do)
    assert DIVERGED not in curve_flags(_curve(stable, [0.0, 130.0, 102.0, 88.0, 70.0, 67.0]))
    # above the bound at the end, though it peaked earlier: still diverged
    assert DIVERGED in curve_flags(_curve(stable, [0.0, 40.0, 300.0, 200.0, 150.0, 120.0]))
    # a PPO curve has no Q columns: never flagged
    ppo = [{k: v for k, v in r.items() if not k.startswith("q_")} for r in _curve([1e4] * 6)]
    assert DIVERGED not in curve_flags(ppo)
    assert RETURN_BOUND == 80.0


def _flags_of_run(run: Path) -> str:
    curve = aggregate.aggregate_curves({0: aggregate.read_curve(run / "curve.tsv")}, str(run))
    return flags.flags_of({"pair": curve}).get("pair", "")


@pytest.mark.slow
def test_a_constructed_divergence_is_flagged_and_a_stable_run_is_not(tmp_path: Path) -> None:
    """Stable: DQN on the toy dialogue. Diverging: WDQN-keep whose expert transitions never end
    and pay +10 a turn, so their bootstrapped values climb to 10 / (1 − γ) = 100, above any
    return of a dialogue, on states the agent's own experience never corrects."""
    dqn.train(toy_env, DQN_TOY, 0, tmp_path / "stable")
    assert DIVERGED not in _flags_of_run(tmp_path / "stable")
    human = toy_human(200)
    endless = HumanData.from_arrays(human.states, human.actions, human.states,
                                    np.zeros(len(human), bool))
    dqn.train(toy_env, replace(DQN_TOY, warm_start="keep", human_turn_reward=10.0), 0,
              tmp_path / "diverging", human=endless)
    assert DIVERGED in _flags_of_run(tmp_path / "diverging")
    rows = aggregate.read_curve(tmp_path / "diverging" / "curve.tsv")
    assert rows["q_expert"].iloc[-1] > RETURN_BOUND and rows["q_expert"].iloc[0] < 10


# ------------------------------------------------------------------- rule-policy experts
class ToyExpert:
    """The toy dialogue's oracle as an expert (the rule policy plays MultiWOZ envs only)."""

    def __init__(self, env):
        self.env, self.rng = env.unwrapped, np.random.default_rng(0)

    def reset(self) -> None:
        pass

    def act(self) -> int:
        return self.env.oracle(self.rng)


def test_rule_memory_plays_the_rule_policy_in_the_world() -> None:
    from dpwa_cli.sim.env import MultiWozEnv
    from tests.fixtures.tiny_world import tiny_resources

    res = tiny_resources(goal_model=True)

    def play(seed: int, reward_fn=None) -> ReplayBuffer:
        env = MultiWozEnv(resources=res)
        return rule_memory(env, rule_expert(env), seed, 12, reward_fn)

    memory, again = play(0), play(0)
    assert np.array_equal(memory.actions, again.actions)  # a pure function of the run seed
    assert np.array_equal(memory.states, again.states)
    assert int(memory.dones.sum()) == 12 and memory.dones[-1] == 1.0
    ends = memory.rewards[memory.dones == 1]
    assert set(ends.tolist()) <= {80.0, -40.0} and (ends == 80.0).any()  # the world's rewards
    assert set(memory.rewards[memory.dones == 0].tolist()) == {-1.0}
    other = play(1)
    assert len(other) != len(memory) or not np.array_equal(other.states, memory.states)
    shaped = play(0, lambda s, a: np.full(len(a), -0.5, np.float32))
    assert np.allclose(shaped.rewards, memory.rewards - 0.5)  # log D added, as for own ones
    with pytest.raises(DpwaError, match="rule policy plays MultiWOZ"):
        RuleExpert(ToyDialogue())


def test_separate_batching_is_whole_batches_one_to_one() -> None:
    own, expert = ReplayBuffer(100, 392), ReplayBuffer(100, 392)
    for buf, r in ((own, 1.0), (expert, 2.0)):
        buf.fill(np.zeros((100, 392), np.uint8), np.zeros(100, np.int64),
                 np.full(100, r, np.float32), np.zeros((100, 392), np.uint8), np.zeros(100))
    rng = np.random.default_rng(0)
    batch, got = dqn._sample_separate(rng, 10, 4, own, expert, 0.5)
    steps = batch["rewards"].reshape(-1, 4)
    assert got == 0.5 and len(steps) == 20
    assert steps[:, 0].tolist() == [2.0, 1.0] * 10  # an expert batch, then an own batch
    assert all(len(set(s)) == 1 for s in steps.tolist())  # never mixed within a batch
    batch, got = dqn._sample_separate(rng, 9, 4, own, expert, 0.25)  # k = 9 · 0.25 / 0.75 = 3
    steps = batch["rewards"].reshape(-1, 4)[:, 0]
    assert got == 0.25 and steps.tolist().count(2.0) == 3 and steps.tolist().count(1.0) == 9


@pytest.mark.slow
def test_rule_experts_and_paper_batching_train_resumably(tmp_path: Path) -> None:
    """WDQN-keep with an expert's episodes, batched the paper code's way: it learns the toy,
    the same seed gives the same curve, and the curve measures Q on both memories."""
    config = replace(DQN_TOY, warm_start="keep", expert_source="rule", rule_episodes=200,
                     expert_batching="separate", target_update_every=200)
    a = dqn.train(toy_env, config, 0, tmp_path / "a", expert_fn=ToyExpert)
    b = dqn.train(toy_env, config, 0, tmp_path / "b", expert_fn=ToyExpert)
    assert a == b and a["last"]["success"] >= 0.5, a
    curve = aggregate.read_curve(tmp_path / "a" / "curve.tsv")
    assert curve["q_expert"].notna().all() and curve["q_own"].iloc[1:].notna().all()
    assert (curve["expert_share"].iloc[1:] == 0.5).all()
    with pytest.raises(DpwaError, match="expert_source"):
        dqn.train(toy_env, replace(config, expert_source="pickle"), 0, tmp_path / "c")
