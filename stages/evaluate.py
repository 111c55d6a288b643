"""Stage `evaluate@<agent>-<reward>` and `baseline@<name>`: each seed's best policy (or a
baseline) on fresh simulated dialogues, in every evaluation world; the eval file and the
per-dialogue table."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli import metrics, params
from dpwa_cli.errors import exit_on_error
from dpwa_cli.failures import table
from dpwa_cli.layout import BASELINES
from dpwa_cli.pipeline import evaluate
from dpwa_cli.pipeline.stage_args import LAYOUT, parser


@exit_on_error
def main() -> None:
    ap = parser(__doc__)
    target = ap.add_mutually_exclusive_group(required=True)
    target.add_argument("--pair", help="e.g. dqn-gan-vae")
    target.add_argument("--baseline", choices=BASELINES)
    ap.add_argument("--out", type=Path, default=None, help="default: the layout's eval file")
    ap.add_argument("--dialogues", type=Path, default=None,
                    help="the per-dialogue table (default: the layout's)")
    args = ap.parse_args()
    p = params.load(args.params)
    name = args.pair or args.baseline
    result, rows = (evaluate.evaluate_pair_dialogues(p, name, LAYOUT) if args.pair
                    else evaluate.evaluate_baseline_dialogues(p, name, LAYOUT))
    table.write(args.dialogues or LAYOUT.dialogue_table(name), rows)
    metrics.write(args.out or LAYOUT.eval_metrics(name), result)
    mean, std = result["mean"], result["std"]
    print(f"{name}: success {mean['success']:.3f} ± {std['success']:.3f}, "
          f"turns {mean['turns']:.2f} ({len(result['seeds'])} seeds, {result['dialogues']} dialogues)")


if __name__ == "__main__":
    main()
