"""Stage `pretrain`: the supervised warm-start policy and the GAIL / AIRL discriminators
pre-trained against it."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli import params
from dpwa_cli.errors import exit_on_error
from dpwa_cli.pipeline import pretrain
from dpwa_cli.pipeline.stage_args import LAYOUT, parser


@exit_on_error
def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--out", type=Path, default=LAYOUT.pretrain_dir)
    ap.add_argument("--metrics", type=Path, default=LAYOUT.pretrain_metrics)
    args = ap.parse_args()
    result = pretrain.run(params.load(args.params), LAYOUT, args.out, args.metrics)
    print(f"warm start: val accuracy {result['policy'].get('val_accuracy')}, simulated success "
          f"{result['policy_sim']['success']}")


if __name__ == "__main__":
    main()
