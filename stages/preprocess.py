"""Stage `preprocess`: replay each split through our DST into state–action Parquet tables."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli import params
from dpwa_cli.errors import exit_on_error
from dpwa_cli.pipeline import preprocess
from dpwa_cli.pipeline.stage_args import LAYOUT, parser


@exit_on_error
def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--raw", type=Path, default=LAYOUT.raw_dir)
    ap.add_argument("--out", type=Path, default=LAYOUT.processed_dir)
    ap.add_argument("--metrics", type=Path, default=LAYOUT.preprocess_metrics)
    args = ap.parse_args()
    preprocess.run(params.load(args.params), args.raw, args.out, args.metrics)


if __name__ == "__main__":
    main()
