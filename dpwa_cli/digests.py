"""Content hashes of artifact files: what a result computed from a file (a judge's score of a
policy) records, so a reader can tell whether it still describes the file there now."""

from __future__ import annotations

import hashlib
from pathlib import Path

from dpwa_cli.errors import DpwaError

#: the field of a judge entry (reports/judges.json) holding the judged model's content hash
MODEL_HASH = "model_sha256"


def file_sha256(path: str | Path) -> str | None:
    """SHA-256 (hex) of the file's bytes; None when there is no such file. Read in chunks, so a
    model of any size is hashed in constant memory."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                digest.update(chunk)
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
        return None
    except OSError as exc:
        raise DpwaError(f"{path}: cannot read it to hash it ({exc.strerror or exc})") from None
    return digest.hexdigest()
