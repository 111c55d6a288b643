"""Every agent × reward pair of dvc.yaml trains and evaluates end to end (mirror profile, tiny
budget, 2 seeds on 2 workers), plus the stages' error behaviour. Every test shares the module's
built project (a minute or more), so the module is ``slow``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from dpwa_cli.errors import DpwaError
from dpwa_cli.layout import PAIRS, REWARD_MODELS, Layout
from tests.helpers import repo_params

REPO = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.mirror, pytest.mark.slow]


def dvc_pairs() -> list[str]:
    return list(yaml.safe_load((REPO / "pairs.yaml").read_text())["pairs"])


def tiny_params() -> dict:
    p = repo_params()
    p["data"]["split_map"] = "mirror"
    p["autoencoder"]["epochs"] = 1
    p["reward"].update(epochs=1, n_eval_generated=200)
    p["pretrain"].update(eval_dialogues=5)
    p["pretrain"]["policy"]["epochs"] = 2
    p["train"].update(seeds=2, frames=400, eval_every=200, eval_episodes=4)
    p["execution"]["workers"] = 2
    p["dqn"].update(train_iterations=10, rule_episodes=5)
    p["ppo"].update(batch_frames=100, critic_warmup_episodes=2, disc_pretrain_steps=20,
                    disc_pretrain_frames=200)
    for group in ("gail", "airl"):
        p[group].update(disc_pretrain_steps=20)
    p["evaluate"]["dialogues"] = 8
    return p


@pytest.fixture(scope="module")
def built(tmp_path_factory, mirror_dir: Path):
    """A project (its :class:`Layout`) with every stage up to `pretrain` built on the mirror at
    tiny size; nothing is resolved against the working directory."""
    from dpwa_cli.pipeline import autoencoder, goals, preprocess, pretrain, reward, vocab

    layout = Layout(tmp_path_factory.mktemp("pipeline"))
    raw = layout.raw_dir
    raw.mkdir(parents=True)
    (raw / "db").symlink_to(mirror_dir / "db")
    for name in ("val.json.zip", "test.json.zip", "da_slot_cnt.json", "goal_model_convlab1.json",
                 "goal_model_convlab2.json"):
        (raw / name).symlink_to(mirror_dir / name)
    p = tiny_params()
    (layout.root / "params.yaml").write_text(yaml.safe_dump(p))
    preprocess.run(p, raw, layout.processed_dir, layout.preprocess_metrics, progress=False)
    vocab.run(p, layout.processed_dir, raw, layout.vocab_dir, layout.preprocess_metrics,
              layout.data_metrics)
    goals.run_all(p, raw, layout.goals_dir)
    for kind in ("vae", "ae"):
        autoencoder.run(p, kind, layout.processed_table("train"), layout.processed_table("val"),
                        layout.autoencoder(kind), layout.autoencoder_metrics(kind), progress=False)
    for name in sorted(set(REWARD_MODELS.values())):  # every reward model a pair reads
        enc, _ = reward.parse_name(name)
        reward.run(p, name, layout.vocab_table("train"), layout.vocab_table("val"), layout.vocab,
                   layout.autoencoder(enc), layout.reward_dir(name), layout.reward_metrics(name),
                   layout.reward_plot(name), progress=False)
    pretrain.run(p, layout, layout.pretrain_dir, layout.pretrain_metrics)
    return layout, p


def test_every_pair_trains_and_evaluates(built) -> None:
    """All pairs' seeds train in one pool of 2 workers (as the stages do, pair by pair), then each
    pair is evaluated and summarised as the evaluate stage does."""
    from dataclasses import replace

    from dpwa_cli.layout import BASELINES
    from dpwa_cli.pipeline import evaluate, train
    from dpwa_cli.pipeline.executor import run_jobs
    from dpwa_cli.pipeline.runs import evaluate_seed, final_eval_seeds, summarise, train_seed

    layout, p = built
    assert dvc_pairs() == list(PAIRS)
    jobs = [job for pair in PAIRS for job in train.jobs_for(p, pair, [0, 1], layout)]
    summaries = run_jobs(train_seed, jobs, workers=2, progress=False)
    assert [s["seed"] for s in summaries] == [j.seed for j in jobs]
    for job in jobs:
        assert (job.out_dir / "best.pt").exists() and (job.out_dir / "curve.tsv").exists()
    evals = run_jobs(evaluate_seed, [replace(j, eval_seeds=final_eval_seeds(8)) for j in jobs],
                     workers=2, progress=False)
    for i, pair in enumerate(PAIRS):
        mean, _ = summarise({"0": evals[2 * i], "1": evals[2 * i + 1]})
        assert 0.0 <= mean["success"] <= 1.0, pair
        assert mean["reward_monitor"] is not None, pair  # Fig. 2's monitor ran
    result = evaluate.evaluate_pair(p, "dqn-human", layout, progress=False)  # the stage's path
    assert result["seeds"] == [0, 1] and result["dialogues"] == 8
    assert result["frames"] == 400  # the seeds' own budget, read from their last checkpoints
    for name in BASELINES:
        assert 0.0 <= evaluate.evaluate_baseline(p, name, layout)["mean"]["success"] <= 1.0


def test_trained_frames_is_the_seeds_common_budget(built, tmp_path: Path) -> None:
    """A pair's stated budget comes from its seeds' last checkpoints (so the PPO family's own
    ``ppo.frames`` is what its tables say); seeds that disagree, or a missing one, are an error."""
    import shutil

    from dpwa_cli.agents.checkpoint import load_policy, save_checkpoint
    from dpwa_cli.pipeline.evaluate import trained_frames
    from dpwa_cli.pipeline.runs import train_seed
    from dpwa_cli.pipeline.train import jobs_for

    layout, p = built
    dirs = []
    for job in jobs_for(p, "ppo-human", [0, 1], layout, pair_dir=tmp_path / "trained"):
        train_seed(job)
        dirs.append(shutil.copytree(job.out_dir, tmp_path / f"seed{job.seed}"))
    assert trained_frames(dirs, "ppo-human") == 400
    payload = {**load_policy(dirs[1] / "last.pt")[1], "frames": 800}
    save_checkpoint(dirs[1] / "last.pt", payload)
    with pytest.raises(DpwaError, match="same frames, got seed0 400, seed1 800"):
        trained_frames(dirs, "ppo-human")
    (dirs[0] / "last.pt").unlink()
    with pytest.raises(DpwaError, match="seed0/last.pt: no trained policy"):
        trained_frames(dirs, "ppo-human")


def test_same_seed_same_curve(built) -> None:
    """Two trainings of one seed into fresh directories give identical curves and evaluations."""
    from dpwa_cli.pipeline.runs import evaluate_seed, final_eval_seeds, train_seed
    from dpwa_cli.pipeline.train import jobs_for

    layout, p = built
    curves = []
    for out in ("a", "b"):
        job = jobs_for(p, "wdqn-gan-vae", [3], layout, pair_dir=layout.root / out, resume=False)[0]
        train_seed(job)
        curves.append((job.out_dir / "curve.tsv").read_text())
        curves.append(json.dumps(evaluate_seed(job.__class__(**{**job.__dict__,
                                               "eval_seeds": final_eval_seeds(6)}))))
    assert curves[0] == curves[2] and curves[1] == curves[3]


def test_missing_reward_model_and_corrupt_checkpoint(built) -> None:
    from dpwa_cli.pipeline import evaluate, train

    layout, p = built
    missing = layout.reward_model("gan-ae-full")
    missing.rename(missing.with_suffix(".bak"))
    try:
        with pytest.raises(DpwaError, match="gan-ae-full/model.pt: reward model not built"):
            train.jobs_for(p, "dqn-gan-ae", [5], layout)
    finally:
        missing.with_suffix(".bak").rename(missing)
    assert not layout.seed_dir("dqn-gan-ae", 5).exists()
    seed_dir = layout.seed_dir("corrupt", 0)
    seed_dir.mkdir(parents=True)
    (seed_dir / "best.pt").write_bytes(b"definitely not a checkpoint")
    from dpwa_cli.pipeline.runs import evaluate_seed, final_eval_seeds

    job = train.jobs_for(p, "dqn-human", [0], layout)[0]
    bad = job.__class__(**{**job.__dict__, "out_dir": seed_dir, "eval_seeds": final_eval_seeds(2)})
    with pytest.raises(DpwaError, match="best.pt: corrupt or unreadable checkpoint"):
        evaluate_seed(bad)
    with pytest.raises(DpwaError, match="not a valid agent-reward pair"):
        evaluate.evaluate_pair(p, "dqn-oracle", layout)


def test_stage_cli_errors_are_one_line(built) -> None:
    layout, _ = built
    work = layout.root
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for args, needle in ((["stages.train", "--pair", "dqn-oracle"], "not a valid agent-reward pair"),
                         (["stages.evaluate", "--pair", "ppo-human"], "run `dvc repro train@ppo-human`")):
        if args[2] == "ppo-human":
            import shutil

            shutil.rmtree(layout.pair_dir("ppo-human"), ignore_errors=True)
        result = subprocess.run([sys.executable, "-m", *args], cwd=work, env=env,
                                capture_output=True, text=True)
        assert result.returncode == 1
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], result.stderr
