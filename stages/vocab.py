"""Stage `vocab`: build the 300-action vocabulary and add an `action` column to the tables."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli import params
from dpwa_cli.errors import exit_on_error
from dpwa_cli.pipeline import vocab
from dpwa_cli.pipeline.stage_args import LAYOUT, parser


@exit_on_error
def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--processed", type=Path, default=LAYOUT.processed_dir)
    ap.add_argument("--raw", type=Path, default=LAYOUT.raw_dir)
    ap.add_argument("--out", type=Path, default=LAYOUT.vocab_dir)
    ap.add_argument("--preprocess-metrics", type=Path, default=LAYOUT.preprocess_metrics)
    ap.add_argument("--metrics", type=Path, default=LAYOUT.data_metrics)
    args = ap.parse_args()
    vocab.run(params.load(args.params), args.processed, args.raw, args.out,
              args.preprocess_metrics, args.metrics)


if __name__ == "__main__":
    main()
