"""Stage `report`: tables, figures, aggregated curves and top-level metrics under reports/."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli import params
from dpwa_cli.errors import exit_on_error
from dpwa_cli.layout import (
    FIGURES_DIR,
    REPORT_CURVES_DIR,
    REPORT_METRICS_FILE,
    RESULTS_FILE,
    RUN_DIR,
    RUN_LOCK_FILE,
    SEEDS_DIR,
)
from dpwa_cli.pipeline import machine, report
from dpwa_cli.pipeline.stage_args import LAYOUT, parser
from dpwa_cli.report import provenance


@exit_on_error
def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--metrics-dir", type=Path, default=LAYOUT.metrics_dir)
    ap.add_argument("--policy-dir", type=Path, default=LAYOUT.policy_dir)
    ap.add_argument("--judges", type=Path, default=LAYOUT.judges)
    ap.add_argument("--warm-start", type=Path, default=LAYOUT.warm_start)
    ap.add_argument("--out", type=Path, default=LAYOUT.reports_dir)
    args = ap.parse_args()
    state = provenance.git_state(LAYOUT.root)
    summary = report.run(params.load(args.params), args.metrics_dir, args.policy_dir, args.out,
                         state["revision"], judges_path=args.judges,
                         run_files=(args.params, LAYOUT.root / RUN_LOCK_FILE), state=state,
                         machine=machine.describe(), warm_start=args.warm_start)
    print(f"wrote {args.out}/{RESULTS_FILE}, {FIGURES_DIR}/, {REPORT_CURVES_DIR}/, {SEEDS_DIR}/, "
          f"{RUN_DIR}/ and {REPORT_METRICS_FILE} "
          f"({sum(1 for k in summary if k not in ('reward', 'data'))} evaluated pairs)")


if __name__ == "__main__":
    main()
