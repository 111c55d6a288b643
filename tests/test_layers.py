"""The package's layers: what each folder of dpwa_cli may import (docs/architecture.md).

Read from the source text, so a new import that runs back up a layer fails here, not in review.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "dpwa_cli"

#: foundations: small modules with no domain knowledge; everyone may import them
BASE = {"errors", "atomic", "json_files", "torch_files", "configs", "layout", "metrics",
        "seeding", "curves", "checkpoints", "threads", "digests"}
#: folder (or top-level module) -> the dpwa_cli folders/modules it may import besides BASE
ALLOWED = {
    "multiwoz": set(),
    "data": {"multiwoz"},
    "sim": {"multiwoz", "data"},
    "reward": {"multiwoz", "data"},
    "agents": {"multiwoz", "data", "sim", "reward"},
    "failures": {"multiwoz", "sim"},
    "report": set(),
    "params_schema": {"multiwoz", "sim"},
    "params": {"params_schema"},
    "pipeline": {"multiwoz", "data", "sim", "reward", "agents", "failures", "report", "params",
                 "params_schema"},
    "judges": set(),
    "help_text": set(),
    "cli_runs": {"multiwoz", "data", "sim", "reward", "agents", "report", "params",
                 "params_schema", "pipeline"},
    "cli": {"help_text", "cli_runs", "multiwoz", "data", "sim", "reward", "agents", "failures",
            "report", "params", "params_schema", "pipeline", "judges"},
}


def _unit(path: Path) -> str:
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else parts[0].removesuffix(".py")


def _imports(path: Path) -> set[str]:
    """The dpwa_cli units ``path`` imports (absolute ``dpwa_cli.x`` and ``from dpwa_cli import x``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] if node.module != "dpwa_cli" else \
                [f"dpwa_cli.{a.name}" for a in node.names]
        else:
            continue
        found |= {n.split(".")[1] for n in names if n.startswith("dpwa_cli.")}
    return found


SOURCES = sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_unit_has_a_rule():
    units = {_unit(p) for p in SOURCES} - {"__init__"}
    assert units <= BASE | set(ALLOWED), sorted(units - BASE - set(ALLOWED))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down(path):
    unit = _unit(path)
    if unit == "__init__":
        return
    allowed = BASE | ALLOWED.get(unit, set()) | {unit}
    if unit in BASE:  # foundations import only other foundations
        allowed = BASE
    bad = sorted(_imports(path) - allowed)
    assert not bad, f"{path.relative_to(PACKAGE)} ({unit}) imports {bad}"


def test_nothing_imports_stages():
    root = PACKAGE.parent
    for folder in ("dpwa_cli", "tests", "benchmarks", "tools", "stages"):
        for path in (root / folder).rglob("*.py"):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                mods = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                        [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                assert not any(m == "stages" or m.startswith("stages.") for m in mods), path
