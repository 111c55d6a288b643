"""Thread settings are fixed before any numeric library loads, so ``execution.workers`` and the
number of seeds never change a bit (issue 24 item 4): importing ``dpwa_cli`` pins one thread per
library, every stage script imports it before numpy or torch, and a seed trains to the same bits
in this process or in a pool of two, even where numpy was loaded first."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import REPO

NUMERIC = {"numpy", "torch", "pandas", "pyarrow", "scipy", "gymnasium", "matplotlib"}


def python(code: str, **env: str) -> str:
    """stdout of ``code`` in a fresh interpreter at the repository root (the variables the
    pinning sets are given other values first, so a missing pin shows)."""
    base = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    base.update({"OPENBLAS_NUM_THREADS": "2", "OMP_NUM_THREADS": "2", **env,
                 "PYTHONPATH": str(REPO)})
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                          timeout=600, env=base)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_importing_dpwa_cli_pins_every_library_before_numpy_loads() -> None:
    out = python("import sys, os, json\nimport dpwa_cli\nfrom dpwa_cli import threads\n"
                 "print(json.dumps([threads.PINNED_IN_TIME, 'numpy' in sys.modules,\n"
                 "                  {k: os.environ[k] for k in threads.THREAD_ENV}]))")
    in_time, numpy_loaded, env = json.loads(out)
    assert in_time and not numpy_loaded
    assert set(env.values()) == {"1"} and "OPENBLAS_NUM_THREADS" in env
    late = python("import numpy\nfrom dpwa_cli import threads\nprint(threads.PINNED_IN_TIME)")
    assert late.strip() == "False"


def test_every_stage_script_imports_dpwa_cli_before_any_numeric_library() -> None:
    for script in sorted((REPO / "stages").glob("*.py")):
        for node in ast.parse(script.read_text()).body:
            if isinstance(node, ast.Import | ast.ImportFrom):
                module = (node.module if isinstance(node, ast.ImportFrom)
                          else node.names[0].name) or ""
                top = module.split(".")[0]
                assert top not in NUMERIC, f"{script.name} imports {module} before dpwa_cli"
                if top == "dpwa_cli":
                    break


RUN = """
{first}
import json, os
from dpwa_cli.pipeline.executor import run_jobs
from tests.fixtures.toy import seed_bits
jobs = [(seed, {out!r}) for seed in (0, 1)]
print(json.dumps({{"main": os.getpid(),
                  "seeds": run_jobs(seed_bits, jobs, workers={workers}, progress=False)}}))
"""


@pytest.mark.slow
def test_the_same_seed_gives_the_same_bits_with_one_and_two_workers(tmp_path: Path) -> None:
    runs = {}
    for name, first, workers in (("one worker", "import dpwa_cli", 1),
                                 ("two workers", "import dpwa_cli", 2),
                                 ("numpy first, one worker", "import numpy, torch", 1)):
        out = tmp_path / name.replace(" ", "-").replace(",", "")
        runs[name] = json.loads(python(RUN.format(first=first, out=str(out), workers=workers)))
    for run in runs.values():
        assert [s["threads"] for s in run["seeds"]] == [1, 1]
    assert {s["pid"] for s in runs["one worker"]["seeds"]} == {runs["one worker"]["main"]}
    late = runs["numpy first, one worker"]  # loaded too early to pin: a fresh worker runs it
    assert runs["numpy first, one worker"]["main"] not in {s["pid"] for s in late["seeds"]}
    bits = {name: [s["bits"] for s in run["seeds"]] for name, run in runs.items()}
    assert len(set(bits["one worker"])) == 2  # two seeds, two trainings
    assert bits["one worker"] == bits["two workers"] == bits["numpy first, one worker"], bits
