"""The goals stage's logic: the three user-goal models, convlab1, convlab2 and corpus.

``convlab1`` (the paper's ConvLab-1 model) and ``convlab2`` (ConvLab-2's default model) are
converted from the fetched ``goal_model_*.json`` raw files; ``corpus`` is dpwa's estimate
from the training split's goals.
"""

from __future__ import annotations

from pathlib import Path

from dpwa_cli.data.convlab import load_split
from dpwa_cli.multiwoz.goal_models import (
    GOAL_MODEL_FILES,
    GOAL_MODEL_NAMES,
    goal_model_path,
    read_convlab_goal_model,
)
from dpwa_cli.multiwoz.goals import GoalModel, estimate_goal_model, save_goal_model
from dpwa_cli.pipeline.preprocess import split_map


def estimate_corpus_model(p: dict, raw_dir: Path) -> GoalModel:
    """dpwa's goal model estimated from the raw train file of the params' split map."""
    return estimate_goal_model(load_split(raw_dir / split_map(p)["train"]))


def run(p: dict, raw_dir: Path, out: Path) -> GoalModel:
    """Write only the corpus model to ``out`` (atomically); return it (single-file callers)."""
    model = estimate_corpus_model(p, raw_dir)
    save_goal_model(model, out)
    return model


def run_all(p: dict, raw_dir: Path, goals_dir: Path) -> dict[str, GoalModel]:
    """Build all three models, then write ``goals_dir/<name>.json`` each atomically.

    Every model is built and validated before the first file is written, so a bad input
    leaves the previous files as they were.
    """
    models = {name: read_convlab_goal_model(raw_dir / GOAL_MODEL_FILES[name], name)
              for name in GOAL_MODEL_FILES}
    models["corpus"] = estimate_corpus_model(p, raw_dir)
    for name in GOAL_MODEL_NAMES:
        save_goal_model(models[name], goal_model_path(name, goals_dir))
    return {name: models[name] for name in GOAL_MODEL_NAMES}
