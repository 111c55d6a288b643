"""Stage `fetch`: place the raw MultiWOZ files into the raw data directory (mirror copy or
download), checking each file's SHA-256."""

from __future__ import annotations

import sys
from pathlib import Path

from dpwa_cli.data.fetch import fetch
from dpwa_cli.errors import DpwaError
from dpwa_cli.pipeline.fetch import config_from_params
from dpwa_cli.pipeline.stage_args import LAYOUT, parser


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, fetch, and turn a DpwaError into one `error:` line and exit status 1."""
    ap = parser(__doc__)
    ap.add_argument("--out", type=Path, default=LAYOUT.raw_dir)
    ap.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    args = ap.parse_args(argv)
    try:
        config = config_from_params(args.params)
        hashes = fetch(args.out, config, progress=not args.no_progress)
    except DpwaError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"fetched {len(hashes)} files into {args.out} (source: {config.source})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
