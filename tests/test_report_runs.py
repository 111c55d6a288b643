"""The report never mixes two runs (issue 24 items 6 and 7): a judge entry counts only where it
carries the content hash of the model the report reads (else "not judged", and no claim tests
it); ``tools/judge.py`` skips entries that are current; curves of another budget are refused,
naming the file; and ``reports/`` is written whole or not at all (a report killed half-way
leaves the previous one intact)."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from dpwa_cli.digests import file_sha256
from dpwa_cli.errors import DpwaError
from dpwa_cli.judges import is_current
from dpwa_cli.pipeline import report
from tests.helpers import REPO

P = {"data": {"split_map": "mirror"}, "train": {"eval_every": 1000}}
PAIR = "ppo-human"


def _eval(metrics_dir: Path, pair: str, seeds: tuple[int, ...], frames: int = 4000) -> None:
    per_seed = {str(s): {"success": 0.5 + 0.1 * s, "frames": 2000} for s in seeds}
    entry = {"pair": pair, "frames": frames, "seeds": list(seeds), "dialogues": 100,
             "per_seed": per_seed, "mean": {"success": 0.55}, "std": {"success": 0.05}}
    path = metrics_dir / "eval" / f"{pair}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(entry))


def _curve(policy_dir: Path, pair: str, seed: int, last: int = 4000, lift: float = 0.0) -> None:
    path = policy_dir / pair / f"seed{seed}" / "curve.tsv"
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [f"{f}\t{0.1 * i + 0.05 * seed + lift:.2f}"
            for i, f in enumerate(range(0, last + 1, 1000))]
    path.write_text("frames\tsuccess\n" + "\n".join(rows) + "\n")


def _run_inputs(tmp_path: Path, seeds=(0, 1)) -> tuple[Path, Path]:
    """The README's quick run: two seeds of ppo-human, each with its best checkpoint."""
    metrics_dir, policy_dir = tmp_path / "metrics", tmp_path / "models" / "policy"
    _eval(metrics_dir, PAIR, seeds)
    for s in seeds:
        _curve(policy_dir, PAIR, s)
        (policy_dir / PAIR / f"seed{s}" / "best.pt").write_bytes(b"quick run, seed %d" % s)
    return metrics_dir, policy_dir


def _judges(out: Path, entries: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "judges.json").write_text(json.dumps(entries))


def _entry(complete: float, model_hash: str | None) -> dict:
    return {"complete": complete, "success": complete - 0.1, "dialogues": 200, "seed": 20200202,
            **({"model_sha256": model_hash} if model_hash is not None else {})}


def _judge_cells(md: str, pair: str) -> list[str]:
    """The row's judge cells (ConvLab-1 complete, strict) of the worlds-and-judges table."""
    lines = md[md.index("## Every policy"):].splitlines()
    header = next(line for line in lines if line.startswith("| agent"))
    row = next(line for line in lines if f"| `{pair}` |" in line)
    cells = dict(zip([c.strip() for c in header.strip("|").split(" | ")],
                     [c.strip() for c in row.strip("|").split(" | ")], strict=True))
    return [cells["ConvLab-1 judge: complete"], cells["ConvLab-1 judge: strict"]]


def test_judge_entries_of_another_run_are_not_judged(tmp_path: Path) -> None:
    """The probe: reports/judges.json holds the converged run's 8 judged seeds (no hash, or the
    hash of another model); the quick run's report shows them as not judged and tests none."""
    metrics_dir, policy_dir = _run_inputs(tmp_path)
    out = tmp_path / "reports"
    now = file_sha256(policy_dir / PAIR / "seed0" / "best.pt")
    entries = {f"models/policy/{PAIR}/seed{s}": {"convlab1": _entry(0.948, None)}
               for s in range(8)}  # judged before hashes were recorded
    entries[f"models/policy/{PAIR}/seed1"] = {"convlab1": _entry(0.95, "0" * 64)}  # another model
    _judges(out, entries)
    report.run(P, metrics_dir, policy_dir, out, "r")
    md = (out / "results.md").read_text()
    assert _judge_cells(md, PAIR)[:2] == ["—", "—"]
    assert "9 such entries left out" not in md and "8 such entries left out" in md
    seeds = json.loads((out / "seeds" / f"{PAIR}.json").read_text())
    assert "convlab1" not in seeds  # the Claims' judge columns test nothing of another run
    # the same seed judged on this run's model counts
    entries[f"models/policy/{PAIR}/seed0"] = {"convlab1": _entry(0.7, now)}
    _judges(out, entries)
    report.run(P, metrics_dir, policy_dir, out, "r")
    md = (out / "results.md").read_text()
    assert _judge_cells(md, PAIR)[:2] == ["0.700 ± 0.000 (1 seed)", "0.600 ± 0.000 (1 seed)"]
    seeds = json.loads((out / "seeds" / f"{PAIR}.json").read_text())
    assert seeds["convlab1"] == {"0": 0.7}


def test_the_warm_start_counts_by_its_hash_and_the_rule_policy_always(tmp_path: Path) -> None:
    metrics_dir, policy_dir = _run_inputs(tmp_path)
    _eval(metrics_dir, "rule", (0,))
    _eval(metrics_dir, "supervised-warmup", (0,))
    warm = tmp_path / "models" / "pretrain" / "policy.pt"
    warm.parent.mkdir(parents=True)
    warm.write_bytes(b"warm start")
    out = tmp_path / "reports"
    _judges(out, {"rule": {"convlab1": _entry(0.98, None)},
                  "warm-start": {"convlab1": _entry(0.4, file_sha256(warm))}})
    report.run(P, metrics_dir, policy_dir, out, "r", warm_start=warm)
    md = (out / "results.md").read_text()
    assert _judge_cells(md, "rule")[0] == "0.980 ± 0.000 (1 seed)"
    assert _judge_cells(md, "supervised-warmup")[0] == "0.400 ± 0.000 (1 seed)"
    warm.write_bytes(b"warm start, retrained")
    report.run(P, metrics_dir, policy_dir, out, "r", warm_start=warm)
    assert _judge_cells((out / "results.md").read_text(), "supervised-warmup")[0] == "—"


def test_a_curve_of_another_budget_is_refused_and_nothing_written(tmp_path: Path) -> None:
    metrics_dir, policy_dir = _run_inputs(tmp_path)
    _curve(policy_dir, PAIR, 1, last=20000)  # the seed's curve of a 20k-frame run
    out = tmp_path / "reports"
    with pytest.raises(DpwaError) as err:
        report.run(P, metrics_dir, policy_dir, out, "r")
    path = policy_dir / PAIR / "seed1" / "curve.tsv"
    assert str(err.value) == (f"{path}: evaluations up to 20,000 frames, expected the trained "
                              f"budget of 4,000 frames (metrics/eval/{PAIR}.json): a curve of "
                              "another budget")
    assert not out.exists()


def _digests(root: Path) -> dict[str, str]:
    return {str(f.relative_to(root)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(root.rglob("*")) if f.is_file()}


#: a report run that is killed (SIGKILL, as kill -9) once its tables are being written, after
#: the figures and curves of the new run exist
KILLED = """
import os, signal, sys
from pathlib import Path
from dpwa_cli.pipeline import report
from dpwa_cli.report import results

def killed(*args, **kwargs):
    os.kill(os.getpid(), signal.SIGKILL)

results.results_markdown = killed
root = Path(sys.argv[1])
report.run({"data": {"split_map": "mirror"}, "train": {"eval_every": 1000}},
           root / "metrics", root / "models" / "policy", root / "reports", "second")
"""


def test_a_report_killed_half_way_leaves_the_previous_one_intact(tmp_path: Path) -> None:
    metrics_dir, policy_dir = _run_inputs(tmp_path)
    out = tmp_path / "reports"
    _judges(out, {})
    (out / "notes.txt").write_text("a reader's notes stay\n")
    report.run(P, metrics_dir, policy_dir, out, "first")
    before = _digests(out)
    assert {"results.md", "judges.json", "notes.txt", "curves/ppo-human.tsv"} <= set(before)
    for s in (0, 1):  # the next run's curves differ, so its figures and curves would too
        _curve(policy_dir, PAIR, s, lift=0.05)
    done = subprocess.run([sys.executable, "-c", KILLED, str(tmp_path)], cwd=REPO,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == -9, done.stderr
    assert _digests(out) == before  # no new figure, curve or table beside the old ones
    report.run(P, metrics_dir, policy_dir, out, "second")  # a whole run then replaces it whole
    after = _digests(out)
    assert after["curves/ppo-human.tsv"] != before["curves/ppo-human.tsv"]
    assert after["judges.json"] == before["judges.json"]
    assert after["notes.txt"] == before["notes.txt"]


def test_judge_tool_skips_entries_that_are_current(tmp_path: Path) -> None:
    root = tmp_path / "project"
    seed_dir = root / "models" / "policy" / PAIR / "seed0"
    seed_dir.mkdir(parents=True)
    (seed_dir / "best.pt").write_bytes(b"policy")
    agent = f"models/policy/{PAIR}/seed0"
    entry = {**_entry(0.7, file_sha256(seed_dir / "best.pt"))}
    assert is_current(entry, agent, root, 200, 20200202)
    assert not is_current(entry, agent, root, 500, 20200202)  # another request
    assert not is_current({**entry, "model_sha256": "0" * 64}, agent, root, 200, 20200202)
    assert not is_current(_entry(0.7, None), agent, root, 200, 20200202)
    assert is_current(_entry(0.9, None), "rule", root, 200, 20200202)
    out = tmp_path / "judges.json"
    out.write_text(json.dumps({agent: {"convlab1": entry, "convlab2": entry}}))
    before = out.read_bytes()
    done = subprocess.run(
        [sys.executable, str(REPO / "tools" / "judge.py"), "--agent", agent, "--root", str(root),
         "--dialogues", "200", "--peer", str(tmp_path / "no-judges-here"), "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=120,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr  # no harness was needed: both entries current
    assert done.stderr.count("current (same model, dialogues and seed): skipped") == 2
    assert out.read_bytes() == before
