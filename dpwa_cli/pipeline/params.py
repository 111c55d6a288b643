"""The params stage: the whole params file and the pairs table checked before any other stage
runs. DVC deletes a stage's outputs before running it, so a value that stage would refuse must be
refused first; every stage depends on this stage's mark, which is the same bytes whenever both
files are valid."""

from __future__ import annotations

from pathlib import Path

from dpwa_cli import layout, metrics, params
from dpwa_cli.errors import DpwaError

#: the mark's content: constant, so a valid edit of params.yaml re-runs no stage through it
MARK = {"params": "valid"}


def run(params_path: Path, out: Path, pairs_path: Path | None = None) -> None:
    """Check ``params_path`` as the pipeline's file (DpwaError naming the key) and the pairs
    table ``pairs_path`` (default: the project's pairs.yaml), every row down to the config
    fields it sets; then write the mark ``out`` unless it already holds it (a refused file
    leaves ``out`` as it was)."""
    params.load(params_path, pipeline=True)
    check_pairs(pairs_path if pairs_path is not None else layout.PAIRS_FILE)
    try:
        if metrics.read(out) == MARK:
            return
    except DpwaError:  # absent or corrupt: write it
        pass
    metrics.write(out, MARK)


def check_pairs(path: Path) -> None:
    """DpwaError naming ``path``, the row and the field unless every row of the pairs table is
    well formed (layout.read_pairs) and trains as written: an algorithm the registry has, config
    fields its config class has (agents.registry.PairSpec.of)."""
    from dpwa_cli.agents.registry import PairSpec  # torch: only the stage that checks needs it

    for row in layout.read_pairs(path).values():
        PairSpec.of(row)
