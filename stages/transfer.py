"""Stage `transfer`: how the transfer study's reward models score the held-out domain's pairs."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli import params
from dpwa_cli.errors import exit_on_error
from dpwa_cli.layout import TRANSFER_REWARD_MODELS
from dpwa_cli.pipeline import transfer
from dpwa_cli.pipeline.reward import HELD_OUT
from dpwa_cli.pipeline.stage_args import LAYOUT, parser


@exit_on_error
def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--vocab", type=Path, default=LAYOUT.vocab)
    ap.add_argument("--table", type=Path, default=LAYOUT.vocab_table("val"))
    ap.add_argument("--models", type=Path, nargs="+",
                    default=[LAYOUT.reward_model(n) for n in TRANSFER_REWARD_MODELS],
                    help="reward model files, each named by its directory")
    ap.add_argument("--out", type=Path, default=LAYOUT.transfer_metrics)
    args = ap.parse_args()
    seed = params.get(params.load(args.params), "base.seed", kind=int)
    result = transfer.run(args.vocab, args.table, {m.parent.name: m for m in args.models},
                          HELD_OUT, seed, args.out)
    for name, parts in result["models"].items():
        h, o = parts["held_out"], parts["other"]
        print(f"{name}: log D of human {HELD_OUT} pairs {h['mean_log_d_human']:.2f} "
              f"(AUC {h['auc_human_vs_swapped']:.3f}), other {o['mean_log_d_human']:.2f} "
              f"(AUC {o['auc_human_vs_swapped']:.3f})")


if __name__ == "__main__":
    main()
