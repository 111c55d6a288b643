"""What a training run writes into its output directory, always atomically:

* ``curve.tsv``  the learning curve, one row per evaluation (rewritten whole at each evaluation);
* ``best.pt``    the policy with the best evaluation so far (success, then return);
* ``last.pt``    the policy at the end of training;
* ``resume.pt``  the full training state, saved at every evaluation; ``train(..., resume=True)``
  continues from it and reproduces the uninterrupted run exactly (a finished run's resume.pt
  makes ``train(..., resume=True)`` return the stored summary at once).

Temporaries live outside the directory (:mod:`dpwa_cli.atomic`), and equal payloads give equal
bytes. The train stage retrains a finished run in a staging directory that replaces it only when
complete (:func:`dpwa_cli.agents.runs.train_protected`), one trainer per seed.

The ``pretrain`` stage's outputs use the same format: the supervised policy via
:func:`save_policy` (algorithm ``"supervised"``), discriminators via :func:`save_discriminator`.

Checkpoints are ``torch.save`` dicts of tensors and plain Python values, loaded with
``weights_only=True``; an unreadable one raises DpwaError naming the file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path

import torch

from dpwa_cli import torch_files
from dpwa_cli.agents.networks import greedy_policy
from dpwa_cli.atomic import write_text
from dpwa_cli.errors import DpwaError

POLICY_FORMAT = "dpwa-policy-v1"
RESUME_FORMAT = "dpwa-resume-v1"
DISCRIMINATOR_FORMAT = "dpwa-discriminator-v1"


class StaleResume(DpwaError):
    """A resume checkpoint saved with other settings than the run asking to resume from it."""


class RunFiles:
    """The file names of one training run (one agent, reward and seed)."""

    def __init__(self, out_dir: Path):
        self.dir = Path(out_dir)
        self.curve = self.dir / "curve.tsv"
        self.best = self.dir / "best.pt"
        self.last = self.dir / "last.pt"
        self.resume = self.dir / "resume.pt"


def save_checkpoint(path: Path, payload: Mapping) -> None:
    torch_files.save(path, payload)


def load_checkpoint(path: Path, expected_format: str) -> dict:
    """Load a checkpoint written by :func:`save_checkpoint`; DpwaError naming ``path`` if bad."""
    payload = torch_files.load(path, "checkpoint")
    if payload.get("format") != expected_format:
        raise DpwaError(f"{path}: not a {expected_format} checkpoint")
    return payload


def save_policy(path: Path, state_dict: Mapping[str, torch.Tensor], algorithm: str, frames: int,
                metrics: Mapping) -> None:
    """A policy checkpoint any stage can load with :func:`load_policy` (greedy action = argmax)."""
    save_checkpoint(path, {
        "format": POLICY_FORMAT,
        "algorithm": algorithm,
        "frames": frames,
        "metrics": dict(metrics),
        "state_dict": {k: v.detach().clone() for k, v in state_dict.items()},
    })


def load_policy(path: Path):
    """(greedy ``obs -> action`` function, checkpoint dict) from a ``best.pt``/``last.pt``."""
    payload = load_checkpoint(path, POLICY_FORMAT)
    return greedy_policy(payload["state_dict"], str(path)), payload


def save_discriminator(path: Path, kind: str, state_dict: Mapping[str, torch.Tensor],
                       metrics: Mapping) -> None:
    """A pre-trained GAIL/AIRL discriminator (adversarial.pretrain_discriminator's output)."""
    save_checkpoint(path, {"format": DISCRIMINATOR_FORMAT, "kind": kind, "metrics": dict(metrics),
                           "state_dict": {k: v.detach().clone() for k, v in state_dict.items()}})


def load_discriminator(path: Path, kind: str) -> dict[str, torch.Tensor]:
    """The state_dict for ``ppo.train(discriminator_init=...)``; DpwaError if not a ``kind`` one."""
    payload = load_checkpoint(path, DISCRIMINATOR_FORMAT)
    if payload.get("kind") != kind:
        raise DpwaError(f"{path}: a {payload.get('kind')} discriminator, expected {kind}")
    return payload["state_dict"]


def load_resume(files: RunFiles, config, extra: Mapping) -> dict | None:
    """The resume state of a run, or None if it has none; refuses one saved with other settings."""
    if not files.resume.exists():
        return None
    payload = load_checkpoint(files.resume, RESUME_FORMAT)
    saved = {"config": payload.get("config"), **{k: payload.get(k) for k in extra}}
    wanted = {"config": asdict(config), **extra}
    if saved != wanted:
        diff = sorted(k for k in wanted if saved.get(k) != wanted[k])
        raise StaleResume(f"{files.resume}: saved with different settings ({', '.join(diff)}); "
                        "delete it or train without resume")
    return payload


def better(new: Mapping, old: Mapping | None) -> bool:
    """Best-checkpoint order: success rate (if the env reports it), then mean return."""
    return old is None or _rank(new) > _rank(old)


def _rank(m: Mapping) -> tuple[float, float]:
    success = m.get("success")
    return (-math.inf if success is None else success, m["return"])


def write_curve(path: Path, rows: Sequence[Mapping]) -> None:
    """The learning curve as TSV (columns of the first row; missing values empty)."""
    if not rows:
        return
    cols = list(rows[0])
    lines = ["\t".join(cols)]
    for row in rows:
        lines.append("\t".join(_cell(row.get(c)) for c in cols))
    write_text(path, "\n".join(lines) + "\n")


def _cell(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)
