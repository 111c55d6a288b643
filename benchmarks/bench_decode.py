"""Micro-benchmark of the action vocabulary's inner loop: decode and map_act.

Decoding runs on every RL step and ``map_act`` on every human turn and every rule-policy act of the
WDQN warm-up, so both must stay in the microseconds. States are real: the val user acts replayed
through our tracker.
Usage: ``PYTHONPATH=. python benchmarks/bench_decode.py [--mirror DIR] [--states N]``.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

from rich.console import Console
from rich.table import Table

from dpwa_cli.data.convlab import load_split
from dpwa_cli.multiwoz.actions import (
    ActionDecoder,
    ActionVocab,
    build_vocab,
    counts_from_da_slot_cnt,
    delexicalise,
)
from dpwa_cli.multiwoz.db import Database
from dpwa_cli.multiwoz.dst import RuleDST, ValueNormalizer, copy_state

DEFAULT_MIRROR = Path(__file__).resolve().parents[2] / "shared/multiwoz"


def replay_states(dialogues: dict, db: Database, limit: int) -> tuple[list, list[dict]]:
    """States at the system turns of ``dialogues`` (in id order) and the system acts there."""
    dst = RuleDST(ValueNormalizer.from_database(db), db)
    states, acts = [], []
    for did in sorted(dialogues):
        log = dialogues[did]["log"]
        state = dst.init_state()
        for i in range(1, len(log), 2):
            dst.update_user(state, log[i - 1]["dialog_act"])
            if len(states) < limit:
                states.append(copy_state(state))
            if log[i]["dialog_act"]:
                acts.append(log[i]["dialog_act"])
            dst.update_system(state, log[i]["dialog_act"])
    return states, acts


def time_decode(decoder: ActionDecoder, states: list) -> tuple[float, int]:
    """Seconds for decoding every index in every state, and the number of decodes."""
    n = len(decoder)
    t0 = time.perf_counter()
    for s in states:
        for i in range(n):
            decoder.decode(i, s)
    return time.perf_counter() - t0, n * len(states)


def time_map(vocab: ActionVocab, acts: list[dict]) -> float:
    t0 = time.perf_counter()
    for a in acts:
        vocab.map_act(a)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mirror", type=Path, default=DEFAULT_MIRROR)
    ap.add_argument("--states", type=int, default=1000, help="val system-turn states to decode in")
    args = ap.parse_args()

    db = Database.load(args.mirror / "db")
    vocab = build_vocab(counts_from_da_slot_cnt(args.mirror / "da_slot_cnt.json"))
    val = load_split(args.mirror / "val.json.zip")
    states, acts = replay_states(val, db, args.states)

    table = Table(title=f"actions inner loop ({len(vocab)} entries, {len(states)} val states)")
    for col in ("operation", "calls", "µs / call"):
        table.add_column(col, justify="right" if col != "operation" else "left")

    decoder = ActionDecoder(vocab, db)
    cold, n = time_decode(decoder, states)
    warm, _ = time_decode(decoder, states)
    table.add_row("decode, first pass (query cache filling)", f"{n:,}", f"{1e6 * cold / n:.2f}")
    table.add_row("decode, second pass (query cache warm)", f"{n:,}", f"{1e6 * warm / n:.2f}")

    fresh = ActionVocab(vocab.entries, recipe=vocab.recipe)
    t_cold = time_map(fresh, acts)
    t_warm = time_map(fresh, acts)
    t0 = time.perf_counter()
    for a in acts:
        delexicalise(a)
    t_delex = time.perf_counter() - t0
    m = len(acts)
    table.add_row("delexicalise (val system acts)", f"{m:,}", f"{1e6 * t_delex / m:.2f}")
    table.add_row("map_act, first pass (memo filling)", f"{m:,}", f"{1e6 * t_cold / m:.2f}")
    table.add_row("map_act, second pass (memoised)", f"{m:,}", f"{1e6 * t_warm / m:.2f}")

    kinds = Counter(fresh.map_act(a)[1] for a in acts)
    console = Console()
    console.print(table)
    console.print("map_act kinds on val: " + ", ".join(
        f"{k} {v} ({100 * v / m:.1f}%)" for k, v in kinds.most_common()))


if __name__ == "__main__":
    main()
