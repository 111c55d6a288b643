"""Stage `goals`: the three user-goal models (convlab1, convlab2, corpus), validated."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli import params
from dpwa_cli.errors import exit_on_error
from dpwa_cli.multiwoz.goal_models import goal_model_path
from dpwa_cli.pipeline import goals
from dpwa_cli.pipeline.stage_args import LAYOUT, parser


@exit_on_error
def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--raw", type=Path, default=LAYOUT.raw_dir)
    ap.add_argument("--out-dir", type=Path, default=LAYOUT.goals_dir)
    args = ap.parse_args()
    models = goals.run_all(params.load(args.params), args.raw, args.out_dir)
    for name, model in models.items():
        print(f"goal model {name}: procedure {model.procedure}, {len(model.domains)} domains, "
              f"{model.n_dialogues} dialogues -> {goal_model_path(name, args.out_dir)}")


if __name__ == "__main__":
    main()
