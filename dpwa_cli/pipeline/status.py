"""``dpwa status``: every pair of the pipeline, its seeds done, in flight and waiting, read from
the seeds' files in the project (dpwa_cli/pipeline/progress.py reads them; nothing is written)."""

from __future__ import annotations

from dpwa_cli.agents import registry
from dpwa_cli.layout import PAIRS, Layout
from dpwa_cli.pipeline.progress import PairStatus, pair_status
from dpwa_cli.pipeline.train import config_for, seeds_from


def pipeline_status(p: dict, layout: Layout) -> list[PairStatus]:
    """Each pair's seeds (``train.seeds``) toward its budget (the frames its config trains), as
    the seed directories under ``layout`` show them now."""
    seeds = seeds_from(p)
    return [pair_status(pair, {s: layout.seed_dir(pair, s) for s in seeds},
                        config_for(p, registry.pair_from_name(pair)).max_frames)
            for pair in PAIRS]
