"""Score dpwa agents under the external judges (../shared/peer): the paper's own ConvLab-1 user
and evaluator, and ConvLab-2's.

    python tools/judge.py --agent rule --agent warm-start \\
        --agent models/policy/ppo-human/seed0 --judge convlab1 --judge convlab2 \\
        --dialogues 500 --seed 20200202 --out reports/judges.json

Each (agent, judge) result is merged into ``--out`` (JSON: agent -> judge -> metrics, with the
content hash of the model judged), which the report shows as a column per judge for the models
whose hash still matches. An entry already current (same dialogues and seed, same model hash) is
skipped unless ``--force``. Without ``--out`` the results are printed as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dpwa_cli.errors import DpwaError
from dpwa_cli.judges import (
    DEFAULT_PEER,
    JUDGES,
    REPO_ROOT,
    is_current,
    load_judges,
    merge_results,
    run_judge,
)
from dpwa_cli.layout import SEED_DIR_NAME, WARM_START


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agent", action="append", required=True,
                    help=f"rule | {WARM_START} | {SEED_DIR_NAME} (repeatable)")
    ap.add_argument("--judge", action="append", choices=sorted(JUDGES),
                    help="convlab1 | convlab2 (repeatable; default both)")
    ap.add_argument("--dialogues", type=int, default=500)
    ap.add_argument("--seed", type=int, default=20200202)
    ap.add_argument("--peer", type=Path, default=DEFAULT_PEER)
    ap.add_argument("--root", type=Path, default=REPO_ROOT, help="the project root")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--force", action="store_true", help="re-judge entries already current")
    args = ap.parse_args(argv)
    try:
        results = []
        done = load_judges(args.out) if args.out is not None else {}
        for agent in args.agent:
            for judge in args.judge or sorted(JUDGES):
                if not args.force and is_current((done.get(agent) or {}).get(judge), agent,
                                                 args.root, args.dialogues, args.seed):
                    print(f"{agent:40s} {judge:9s} current (same model, dialogues and seed): "
                          "skipped", file=sys.stderr)
                    continue
                r = run_judge(judge, agent, root=args.root, dialogues=args.dialogues,
                              seed=args.seed, peer_dir=args.peer)
                print(f"{agent:40s} {judge:9s} complete {r['complete']:.3f} "
                      f"success {r['success']:.3f}", file=sys.stderr)
                results.append(r)
        if args.out is not None and results:
            merge_results(args.out, results)
        else:
            print(json.dumps(results, indent=1))
    except DpwaError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
