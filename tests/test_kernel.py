"""The compiled kernel is built from its source on first use into a per-user cache (issue 24
item 3): never inside the package (a folder DVC hashes), found from any copy of the source (as
DVC's temporary copies are), and a build of other source is one line naming it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dpwa_cli.agents import kernel
from dpwa_cli.errors import DpwaError
from tests.helpers import REPO

PACKAGE = REPO / "dpwa_cli"


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch) -> Path:
    """An empty kernel cache of this test's own (``load`` forgets what it loaded before)."""
    monkeypatch.setenv("DPWA_KERNEL_CACHE", str(tmp_path / "cache"))
    kernel.load.cache_clear()
    yield tmp_path / "cache"
    kernel.load.cache_clear()


def files_under(root: Path) -> set[str]:
    return {str(f.relative_to(root)) for f in root.rglob("*")
            if f.is_file() and "__pycache__" not in f.parts}


@pytest.mark.slow
def test_first_use_builds_into_the_cache_and_nothing_into_the_package(cache: Path) -> None:
    before = files_under(PACKAGE)
    module = kernel.load()
    assert Path(module.__file__).is_relative_to(cache)
    assert module.source_sha == kernel.source_sha()
    assert files_under(PACKAGE) == before
    assert kernel.load() is module  # built once, loaded once


def test_the_build_is_named_by_its_source(tmp_path: Path, cache: Path) -> None:
    copy = tmp_path / "elsewhere" / "_qkernel.c"
    copy.parent.mkdir()
    shutil.copy(kernel.SOURCE, copy)
    assert kernel.build_file("clones", copy) == kernel.build_file("clones")  # any folder
    copy.write_text(copy.read_text() + "\n/* changed */\n")
    assert kernel.build_file("clones", copy) != kernel.build_file("clones")
    assert len({kernel.build_file(p) for p in kernel.PATHS}) == len(kernel.PATHS)


@pytest.mark.slow
def test_a_build_of_other_source_is_named_in_one_line(tmp_path: Path, cache: Path) -> None:
    """A build from older source (here: without the optimiser steps PPO calls) standing where
    the current source's build belongs: one line naming the file and the fix, and it loads
    nothing."""
    old = tmp_path / "_qkernel.c"
    text = kernel.SOURCE.read_text()
    for method in ("adam", "rmsprop"):
        text = "\n".join(ln for ln in text.splitlines() if not ln.lstrip().startswith(
            f'{{"{method}",'))
    old.write_text(text)
    target = kernel.build_file()
    kernel.compile_to(target, source=old)
    with pytest.raises(DpwaError) as err:
        kernel.load()
    message = str(err.value)
    assert "\n" not in message and str(target) in message
    assert "built from other source" in message and "delete it" in message


def test_a_missing_compiler_is_one_line(cache: Path, monkeypatch) -> None:
    monkeypatch.setenv("CC", "/nonexistent/cc")
    with pytest.raises(DpwaError, match="cannot build the compiled kernel") as err:
        kernel.load()
    assert "\n" not in str(err.value) and "install a C compiler" in str(err.value)
    monkeypatch.setenv("CC", "false")
    with pytest.raises(DpwaError, match="cannot build the compiled kernel with `false`"):
        kernel.load()
    assert not any(cache.rglob("*.so"))  # nothing half-built is left to load


@pytest.mark.slow
def test_a_copy_of_the_source_without_any_build_finds_the_kernel(tmp_path: Path) -> None:
    """What DVC's ``exp run --temp`` and ``--queue`` run in: a copy of the tracked files and no
    build; the copy's own package builds (or finds) the kernel and trains with it."""
    copy = tmp_path / "copy"
    shutil.copytree(PACKAGE, copy / "dpwa_cli",
                    ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    code = ("import dpwa_cli, numpy as np, torch\n"
            "from dpwa_cli.agents.qlearner import QLearner\n"
            "q = QLearner((392, 300), 100, 0.9, None, torch.Generator().manual_seed(0))\n"
            "s = (np.arange(392 * 32).reshape(32, 392) % 7 == 0).astype(np.uint8)\n"
            "q.train_round(s, np.arange(32) % 300, np.ones(32, np.float32), 16, 1e-3)\n"
            "print(dpwa_cli.__file__, q.adam_steps)\n")
    env = {**os.environ, "DPWA_KERNEL_CACHE": str(tmp_path / "cache")}
    env.pop("PYTHONPATH", None)
    done = subprocess.run([sys.executable, "-c", code], cwd=copy, capture_output=True, text=True,
                          timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    path, steps = done.stdout.split()
    assert Path(path).is_relative_to(copy) and steps == "2"
