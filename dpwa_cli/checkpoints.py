"""The resume scheme every trainer shares: a fingerprint of settings and inputs, checked on load.

A resume checkpoint stores ``fingerprint(settings, arrays, tensors)`` of everything its training
state depends on (the config less what may grow, e.g. an epoch budget; digests or contents of the
input data; the weights of a frozen input model). Resuming recomputes it and refuses a file whose
fingerprint differs with :class:`StaleResume`, a one-line DpwaError naming the file; the caller
decides whether to stop or to start afresh. Files are ``torch_files`` dicts with a ``format`` tag.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch

from dpwa_cli import torch_files
from dpwa_cli.errors import DpwaError


class StaleResume(DpwaError):
    """A resume checkpoint saved with other settings or inputs than the run asking to resume."""


def fingerprint(settings: Mapping, arrays: Sequence[np.ndarray] = (),
                tensors: Mapping[str, torch.Tensor] | None = None) -> str:
    """SHA-256 (hex) of ``settings`` (JSON, sorted keys), each array's dtype, shape and bytes,
    and each named tensor's name and bytes (in name order)."""
    h = hashlib.sha256()
    h.update(json.dumps(settings, sort_keys=True).encode())
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    for k, v in sorted((tensors or {}).items()):
        h.update(k.encode())
        h.update(v.detach().numpy().tobytes())
    return h.hexdigest()


def load(path: str | Path, expected_format: str) -> dict:
    """A checkpoint dict whose ``format`` is ``expected_format``; DpwaError naming ``path`` if it
    is missing, unreadable or of another format."""
    payload = torch_files.load(path, "checkpoint")
    if payload.get("format") != expected_format:
        raise DpwaError(f"{path}: not a {expected_format} checkpoint")
    return payload


def check_resume(path: str | Path, payload: Mapping, wanted: str) -> None:
    """Raise :class:`StaleResume` naming ``path`` unless ``payload`` carries fingerprint ``wanted``."""
    if payload.get("fingerprint") != wanted:
        raise StaleResume(f"{path}: saved with different settings or inputs than this run's")


def load_resume(path: str | Path, expected_format: str, wanted: str) -> dict | None:
    """The resume checkpoint at ``path``, None if there is none; :class:`StaleResume` if it was
    saved with another fingerprint than ``wanted``."""
    if not Path(path).exists():
        return None
    payload = load(path, expected_format)
    check_resume(path, payload, wanted)
    return payload
