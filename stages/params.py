"""Stage `params`: check the whole params.yaml and pairs.yaml before any other stage runs (or
deletes anything)."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli.errors import exit_on_error
from dpwa_cli.layout import PAIRS_FILE
from dpwa_cli.pipeline import params as stage
from dpwa_cli.pipeline.stage_args import parser


@exit_on_error
def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--pairs", type=Path, default=PAIRS_FILE, help="the pairs table")
    ap.add_argument("--out", type=Path, required=True, help="the mark every stage depends on")
    args = ap.parse_args()
    stage.run(args.params, args.out, args.pairs)
    print(f"{args.params}, {args.pairs}: valid")


if __name__ == "__main__":
    main()
