"""Stage `goals`: estimate the user-goal model from the training split's goals."""

from __future__ import annotations

import argparse
from pathlib import Path

from dpwa_cli import params
from dpwa_cli.data.convlab import load_split
from dpwa_cli.errors import exit_on_error
from dpwa_cli.multiwoz.goals import GoalModel, estimate_goal_model, save_goal_model
from stages.preprocess import split_map


def run(p: dict, raw_dir: Path, out: Path) -> GoalModel:
    """Write ``out`` (the goal model JSON, atomically) from the raw train file; return the model."""
    train_file = raw_dir / split_map(p)["train"]
    model = estimate_goal_model(load_split(train_file))
    save_goal_model(model, out)
    return model


@exit_on_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument("--raw", type=Path, default=Path("data/raw/multiwoz"))
    parser.add_argument("--out", type=Path, default=Path("data/goals/goal_model.json"))
    args = parser.parse_args()
    model = run(params.load(args.params), args.raw, args.out)
    print(f"goal model from {model.n_dialogues} dialogues, {len(model.domains)} domains"
          f" -> {args.out}")


if __name__ == "__main__":
    main()
