"""What a committed report was made from, so a reader can re-derive it: ``reports/run/`` holds
the params.yaml and dvc.lock of the run, and ``provenance.json`` the git revision the report
stage ran at, whether the tracked files (outside ``reports/``) differed from it, and the
machine (CPU, the DQN kernel's code path, Python, torch, numpy and their BLAS).

The copied dvc.lock leaves out the report stage's own entry: DVC writes it after the stage, so
keeping it would make a second run of the report differ from the first."""

from __future__ import annotations

import subprocess
from pathlib import Path

import yaml

from dpwa_cli import metrics
from dpwa_cli.atomic import atomic_path
from dpwa_cli.layout import PROVENANCE_FILE, RUN_LOCK_FILE, RUN_PARAMS_FILE

REPORT_STAGE = "report"


def git_state(root: Path) -> dict:
    """{"revision": short HEAD or "unknown", "dirty": tracked changes outside reports/ and
    params.yaml, or None outside a git checkout}.

    params.yaml is left out because the run's own copy is recorded whole in reports/run/: a run
    made with ``dvc exp run -S`` (which writes its values into params.yaml) is still the
    committed code, and its values are what reports/run/params.yaml shows."""
    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True,
                                 timeout=30)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout if out.returncode == 0 else None

    rev = git("rev-parse", "--short", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)reports",
                 ":(exclude)params.yaml")
    return {"revision": rev.strip() if rev and rev.strip() else "unknown",
            "dirty": None if status is None else bool(status.strip())}


def lock_without_report(lock_text: str) -> str:
    """dvc.lock without the report stage's entry (same order and values otherwise)."""
    lock = yaml.safe_load(lock_text) or {}
    stages = lock.get("stages")
    if isinstance(stages, dict):
        stages.pop(REPORT_STAGE, None)
    return yaml.safe_dump(lock, sort_keys=False, allow_unicode=True)


def write_run(out: Path, params_path: Path, lock_path: Path | None, state: dict,
              machine: dict | None = None) -> None:
    """``out`` = reports/run/: params.yaml, dvc.lock (when the run has one) and
    provenance.json (with ``machine``, the machine the run was made on, when given), written
    whole or not at all."""
    with atomic_path(out) as tmp:
        tmp.mkdir()
        (tmp / RUN_PARAMS_FILE).write_bytes(Path(params_path).read_bytes())
        has_lock = lock_path is not None and Path(lock_path).is_file()
        if has_lock:
            (tmp / RUN_LOCK_FILE).write_text(lock_without_report(Path(lock_path).read_text()))
        metrics.write(tmp / PROVENANCE_FILE, {
            "report_revision": state.get("revision"), "dirty": state.get("dirty"),
            "dvc_lock": has_lock, **({"machine": machine} if machine else {}),
            "note": "params.yaml and dvc.lock are the run's own; the revision is the one the "
                    "report stage ran at; dirty: tracked files outside reports/ and params.yaml "
                    "(recorded in run/params.yaml) differed from it"})
