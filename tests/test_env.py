"""The Gymnasium env and the batched stepper: API checks, rewards, seeding, batched == single."""

from __future__ import annotations

import warnings
import zlib
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from dpwa_cli.errors import DpwaError
from dpwa_cli.sim import ENV_ID
from dpwa_cli.sim.env import MultiWozEnv, SimResources
from dpwa_cli.sim.session import SessionConfig, episode_seeds
from dpwa_cli.sim.vector import BatchedSessions, VectorMultiWozEnv
from tests.fixtures.tiny_world import TABLES, tiny_split, tiny_vocab
from tests.helpers import write_env_artifacts


def _policy(obs: np.ndarray, n: int = 150) -> int:
    """A deterministic 'random' policy: a hash of the state bits."""
    return zlib.crc32(obs.tobytes()) % n


def test_check_env(res: SimResources) -> None:
    env = gym.make(ENV_ID, resources=res)  # with a spec, so the checker re-makes it per mode
    assert env.observation_space == gym.spaces.MultiBinary(392)
    assert env.action_space == gym.spaces.Discrete(len(res.vocab))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped)


def test_make_and_random_steps(res: SimResources) -> None:
    env = gym.make(ENV_ID, resources=res, render_mode="ansi")
    env.action_space.seed(0)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.uint8 and obs.shape == (392,) and info["episode_seed"] == 0
    episodes, ret, steps = 0, 0.0, 0
    for _ in range(300):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        ret += r
        steps += 1
        assert env.observation_space.contains(obs)
        if term or trunc:
            assert r in (80.0, -40.0)
            assert ret == r - (steps - 1)
            assert info["system_actions"] == steps and info["turns"] == 2 * steps + 1
            assert set(info) >= {"success", "complete", "inform_f1", "book_rate", "malformed"}
            episodes += 1
            ret, steps = 0.0, 0
            obs, info = env.reset()
        else:
            assert r == -1.0 and info == {}
    assert episodes >= 10
    assert isinstance(env.render(), str) and env.unwrapped.session.last_user_act
    with pytest.raises(DpwaError, match="action"):
        env.unwrapped.step(len(res.vocab))


def test_seeding_is_deterministic(res: SimResources) -> None:
    def run(seed: int | None, env: MultiWozEnv) -> list:
        out = []
        obs, info = env.reset(seed=seed)
        out.append((obs.tolist(), info["episode_seed"]))
        for _ in range(60):
            obs, r, term, trunc, info = env.step(_policy(obs))
            out.append((obs.tolist(), r, term, trunc, info))
            if term or trunc:
                obs, info = env.reset()
                out.append((obs.tolist(), info["episode_seed"]))
        return out

    a, b = MultiWozEnv(resources=res), MultiWozEnv(resources=res)
    assert run(7, a) == run(7, b)
    assert run(None, MultiWozEnv(resources=res)) == run(None, MultiWozEnv(resources=res))
    obs_k, _ = a.reset(options={"episode_seed": 123})
    obs_s, _ = b.reset(seed=123)
    assert (obs_k == obs_s).all()


def test_success_criterion_and_cap_truncation(res: SimResources) -> None:
    env = MultiWozEnv(resources=res, cap_truncates=True, success_criterion="complete")
    env.reset(seed=1)
    general = res.vocab.index(("general-reqmore-none",))
    for step in range(1, 21):
        _, r, term, trunc, info = env.step(general)
        if step < 20:
            assert (r, term, trunc) == (-1.0, False, False)
    assert (r, term, trunc) == (-40.0, False, True) and info["capped"]
    env = MultiWozEnv(resources=res)
    env.reset(seed=1)
    for _ in range(20):
        _, r, term, trunc, info = env.step(general)
    assert (term, trunc) == (True, False)
    with pytest.raises(DpwaError, match="success_criterion"):
        MultiWozEnv(resources=res, success_criterion="happy")


def test_env_from_artifact_paths(tmp_path: Path) -> None:
    db_dir, vocab_path, split = write_env_artifacts(tmp_path)
    env = gym.make(ENV_ID, db_dir=str(db_dir), vocab_path=str(vocab_path),
                   goal_split=str(split))
    obs, _ = env.reset(seed=0)
    assert obs.any()
    with pytest.raises(DpwaError, match="goal_model.json"):
        MultiWozEnv(db_dir=db_dir, vocab_path=vocab_path,
                    goal_model_path=tmp_path / "goal_model.json")


def _single_episodes(res: SimResources, seeds: list[int]) -> dict[int, tuple]:
    """Per seed: (transitions, metrics) of the hash policy, one session at a time."""
    s = res.session(SessionConfig())
    out = {}
    for seed in seeds:
        s.reset(seed)
        trans, done = [], False
        while not done:
            before = s.obs.copy()
            a = _policy(before)
            _, done = s.step_index(a)
            trans.append((before.tobytes(), a, s.obs.tobytes(), done))
        out[seed] = (trans, s.metrics())
    return out


def test_batched_equals_single(res: SimResources) -> None:
    seeds = episode_seeds(11, 13)
    single = _single_episodes(res, seeds)
    batch = BatchedSessions(4, res)
    batch.start(seeds)
    running: dict[int, list] = {i: [] for i in range(4)}
    batched: dict[int, tuple] = {}
    while batch.running:
        before = batch.obs.copy()
        was_active = batch.active.copy()
        slot_seeds = [s.seed for s in batch.sessions]
        actions = [_policy(before[i]) for i in range(4)]
        finished = batch.step(np.array(actions))
        ends = {f.slot: f for f in finished}
        for i in range(4):
            if not was_active[i]:
                assert i not in ends and not batch.active[i]
                continue
            after = batch.final_obs[i] if batch.done[i] else batch.obs[i]
            running[i].append((before[i].tobytes(), actions[i], after.tobytes(),
                               bool(batch.done[i])))
            if i in ends:
                assert ends[i].seed == slot_seeds[i]
                batched[ends[i].seed] = (running[i], ends[i].metrics)
                running[i] = []
    assert batched.keys() == single.keys()
    for seed in seeds:
        assert batched[seed] == single[seed]


def test_vector_env_matches_single_env(res: SimResources) -> None:
    venv = VectorMultiWozEnv(3, resources=res)
    obs, info = venv.reset(seed=5)
    assert obs.shape == (3, 392) and obs.dtype == np.uint8
    seeds = info["episode_seed"].tolist()
    assert seeds == episode_seeds(5, 3)
    env = MultiWozEnv(resources=res)
    expected = {}
    for seed in episode_seeds(5, 12):
        o, _ = env.reset(options={"episode_seed": seed})
        rewards, done = [], False
        while not done:
            o, r, term, trunc, last = env.step(_policy(o))
            rewards.append(r)
            done = term or trunc
        expected[seed] = (rewards, last)
    got: dict[int, list] = {i: [] for i in range(3)}
    seen = {}
    current = list(seeds)
    for _ in range(200):
        obs, r, term, trunc, infos = venv.step(np.array([_policy(o) for o in obs]))
        for i in range(3):
            got[i].append(float(r[i]))
            if term[i] or trunc[i]:
                final = {k: v[i] for k, v in infos["final_info"].items() if not k.startswith("_")}
                assert infos["_final_obs"][i] and final["episode_seed"] == current[i]
                seen[current[i]] = (got[i], final)
                got[i] = []
                current[i] = int(venv.batch.sessions[i].seed)
    compared = 0
    for seed, (rewards, final) in seen.items():
        if seed in expected:
            exp_rewards, exp_info = expected[seed]
            assert rewards == exp_rewards
            assert {k: final[k] for k in exp_info} == {
                k: (final[k] if v is None and np.isnan(final[k]) else v)
                for k, v in exp_info.items()}
            compared += 1
    assert compared >= 6


def test_vector_env_seed_options_and_idle_batches(res: SimResources) -> None:
    venv = VectorMultiWozEnv(3, resources=res, copy=False)
    obs, info = venv.reset(options={"seeds": [4, 5, 6, 7]})
    assert info["episode_seed"].tolist() == [4, 5, 6]
    assert obs is venv.batch.obs
    batch = BatchedSessions(5, res)
    batch.start([1, 2])
    assert batch.active.tolist() == [True, True, False, False, False]
    assert not batch.obs[2:].any()
    with pytest.raises(DpwaError, match="actions"):
        batch.step([0, 0])
    while batch.running:
        batch.step([0] * 5)
    assert not batch.active.any()


# --- gym.make inside a project -----------------------------------------------------------------

def _tiny_project(root: Path, goals: dict) -> Path:
    """A dpwa project (dvc.yaml, DB, vocabulary, corpus goal model) of the tiny world whose goal
    model is estimated from ``goals`` (a ConvLab split)."""
    from dpwa_cli.layout import Layout
    from dpwa_cli.multiwoz.goals import estimate_goal_model, save_goal_model
    from tests.helpers import write_project

    root.mkdir(parents=True)
    write_project(root, TABLES, tiny_vocab())
    save_goal_model(estimate_goal_model(goals), Layout(root).goal_model("corpus"))
    return root


def test_make_finds_the_project_from_the_working_directory(tmp_path: Path,
                                                           monkeypatch) -> None:
    """gym.make(ENV_ID) in a project's subfolder plays that project's artifacts; an explicit
    project= wins over the working directory's; outside a project, one line says what to pass."""
    split = tiny_split()
    here = _tiny_project(tmp_path / "here", split)
    first = dict(list(split.items())[:1])  # another project: one goal only
    other = _tiny_project(tmp_path / "other", first)
    (here / "notebooks").mkdir()
    monkeypatch.chdir(here / "notebooks")
    env = gym.make(ENV_ID)
    mine = env.unwrapped.resources.goals.to_json()
    assert mine == SimResources.load(project=here).goals.to_json()
    obs, _ = env.reset(seed=3)
    assert obs.any()
    explicit = gym.make(ENV_ID, project=other).unwrapped.resources.goals
    assert explicit.to_json() == SimResources.load(project=other).goals.to_json()
    assert explicit.to_json() != mine
    outside = tmp_path / "outside"
    outside.mkdir()
    monkeypatch.chdir(outside)
    with pytest.raises(DpwaError) as err:
        gym.make(ENV_ID)
    message = str(err.value)
    assert "\n" not in message and str(outside) in message
    assert "not inside a dpwa project" in message and "project=" in message
    assert gym.make(ENV_ID, project=here).reset(seed=3)[0].tobytes() == obs.tobytes()
