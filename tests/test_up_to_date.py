"""The pipeline stays up to date when nothing but Python's bytecode or a compiled build changed:
the repository's ``.dvcignore`` leaves ``__pycache__/`` and ``*.so`` out of every code folder a
stage of ``dvc.yaml`` hashes (issue 24 item 2). Checked with DVC itself on a copy of the code."""

from __future__ import annotations

import compileall
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.helpers import REPO


def code_deps() -> list[str]:
    """Every code path (under dpwa_cli/ or stages/) a stage of the repository's dvc.yaml lists."""
    spec = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    deps: set[str] = set()
    for stage in spec.values():
        for dep in stage.get("do", stage)["deps"]:
            if dep.startswith(("dpwa_cli/", "stages/")) and "$" not in dep:
                deps.add(dep)
    return sorted(deps)


def dvc(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dvc", *args], cwd=root, capture_output=True,
                          text=True, timeout=300, env={**os.environ, "DVC_NO_ANALYTICS": "1"})


@pytest.fixture()
def project(tmp_path: Path) -> Path:
    """A DVC project of the repository's code and ``.dvcignore``, and one stage depending on
    every code path dvc.yaml's stages hash; reproduced once, with no bytecode anywhere."""
    root = tmp_path / "project"
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.so")
    for folder in ("dpwa_cli", "stages"):
        shutil.copytree(REPO / folder, root / folder, ignore=skip)
    shutil.copy(REPO / ".dvcignore", root / ".dvcignore")
    stage = {"cmd": "python -c \"open('done.txt', 'w').write('done')\"", "deps": code_deps(),
             "outs": ["done.txt"]}
    (root / "dvc.yaml").write_text(yaml.safe_dump({"stages": {"code": stage}}))
    assert dvc(root, "init", "--no-scm", "-q").returncode == 0
    done = dvc(root, "repro")
    assert done.returncode == 0, done.stderr
    return root


@pytest.mark.slow
def test_bytecode_and_a_built_kernel_leave_the_pipeline_up_to_date(project: Path) -> None:
    assert any("/" in d and not d.endswith(".py") for d in code_deps())  # folders are hashed
    assert "up to date" in dvc(project, "status").stdout
    for folder in ("dpwa_cli", "stages"):  # what `python -m stages.x` or `dpwa` writes
        assert compileall.compile_dir(project / folder, quiet=1, force=True)
    assert list((project / "dpwa_cli/agents").glob("__pycache__/*.pyc"))
    (project / "dpwa_cli/agents/_qkernel.cpython-311-x86_64-linux-gnu.so").write_bytes(b"\x7fELF")
    status = dvc(project, "status")
    assert status.returncode == 0 and "up to date" in status.stdout, status.stdout
    (project / "dpwa_cli/agents/qlearner.py").write_text("# a real change\n", encoding="utf-8")
    assert "changed deps" in dvc(project, "status").stdout  # the hash does see source
