"""Does a policy trained in one of dpwa's worlds score the same under that world's real judge?

    python benchmarks/world_transfer.py --policy runs/paper/ppo-human/seed0 --world paper \\
        --policy runs/convlab2/ppo-human/seed0 --world convlab2 [--dialogues 500] [--root .]

Each policy (a training output directory of the project at ``--root``) is played, through the
act-level agent API, inside dpwa's world (its goal model from the goals stage) and under the
judge that world reproduces (``paper`` -> the paper's ConvLab-1 code, ``convlab2`` ->
ConvLab-2). A faithful world gives the same success within a few points.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dpwa_cli.agents import load
from dpwa_cli.judges import DEFAULT_PEER, JUDGES, run_judge
from dpwa_cli.layout import Layout
from dpwa_cli.multiwoz.goal_models import load_named_goal_model
from dpwa_cli.sim.external import play
from dpwa_cli.sim.session import DialogueSession, SessionConfig, episode_seeds
from dpwa_cli.sim.world import get_world

JUDGE_OF = {j.world: name for name, j in JUDGES.items()}
KEYS = ("success", "complete", "book_rate", "inform_f1", "system_actions")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", action="append", required=True, type=Path)
    ap.add_argument("--world", action="append", required=True, choices=sorted(JUDGE_OF))
    ap.add_argument("--root", type=Path, default=Path("."))
    ap.add_argument("--dialogues", type=int, default=500)
    ap.add_argument("--seed", type=int, default=20200202)
    ap.add_argument("--peer", type=Path, default=DEFAULT_PEER)
    args = ap.parse_args(argv)
    if len(args.policy) != len(args.world):
        ap.error("give one --world per --policy")
    root = args.root.resolve()
    rows = []
    for policy, world in zip(args.policy, args.world, strict=True):
        w = get_world(world, "--world")
        agent = load(root / policy, root=root, world=world)
        goals = load_named_goal_model(w.goal_model, Layout(root).goals_dir)
        session = DialogueSession(agent.db, None, None, goals, SessionConfig(world=w))
        home = play(agent, session, episode_seeds(args.seed, args.dialogues))
        judge = JUDGE_OF[world]
        judged = run_judge(judge, str(policy), root=root, dialogues=args.dialogues,
                           seed=args.seed, peer_dir=args.peer)
        row = {"policy": str(policy), "world": world, "judge": judge,
               "home": {k: home.get(k) for k in KEYS},
               "judge_result": {k: judged.get(k) for k in ("success", "complete", "book_rate",
                                                            "inform_F1", "sys_turns")}}
        rows.append(row)
        print(f"{policy} ({world}): home success {home['success']:.3f} complete "
              f"{home['complete']:.3f} | {judge} judge success {judged['success']:.3f} complete "
              f"{judged['complete']:.3f}", file=sys.stderr)
    print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
