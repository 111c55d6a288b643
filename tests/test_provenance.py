"""What a committed report was made from: reports/run/ (the run's params.yaml and dvc.lock, the
report's revision and a dirty flag) and reports/seeds/ (every per-seed value the Claims test),
from which the Claims section re-derives exactly."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
import yaml

from dpwa_cli.digests import file_sha256
from dpwa_cli.pipeline import report
from dpwa_cli.report import claims, provenance, tables
from tests.helpers import committed

REPO = Path(__file__).resolve().parents[1]
P = {"base": {"profile": "quick"}, "data": {"split_map": "mirror"}, "train": {"eval_every": 1000}}


def _claims(md: str) -> str:
    return "## Claims" + md.split("## Claims", 1)[1].split("\n## ", 1)[0]


def _inputs(tmp: Path) -> tuple[Path, Path]:
    """Two evaluated pairs of two seeds with 5-row curves (eval every 1000 frames)."""
    metrics_dir, policy_dir = tmp / "metrics", tmp / "models" / "policy"
    (metrics_dir / "eval").mkdir(parents=True)
    for k, pair in enumerate(("dqn-human", "dqn-gan-vae")):
        success = {s: 0.3 + 0.2 * k + 0.05 * s for s in (0, 1)}
        entry = {"pair": pair, "frames": 4000, "seeds": [0, 1], "dialogues": 100,
                 "per_seed": {str(s): {"success": v, "frames": 2000} for s, v in success.items()},
                 "mean": {"success": sum(success.values()) / 2}, "std": {"success": 0.025}}
        (metrics_dir / "eval" / f"{pair}.json").write_text(json.dumps(entry))
        for s in (0, 1):
            rows = ["frames\tsuccess"] + [f"{f}\t{0.1 * i + 0.05 * s + 0.1 * k:.2f}"
                                          for i, f in enumerate(range(0, 5000, 1000))]
            path = policy_dir / pair / f"seed{s}" / "curve.tsv"
            path.parent.mkdir(parents=True)
            path.write_text("\n".join(rows) + "\n")
    return metrics_dir, policy_dir


def _project(tmp_path: Path) -> tuple[Path, Path, Path, Path]:
    metrics_dir, policy_dir = _inputs(tmp_path)
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(P))
    lock = tmp_path / "dvc.lock"
    lock.write_text(yaml.safe_dump({"schema": "2.0", "stages": {
        "fetch": {"cmd": "python -m stages.fetch", "outs": [{"path": "data/raw", "md5": "ab"}]},
        "report": {"cmd": "python -m stages.report"}}}, sort_keys=False))
    (tmp_path / "reports").mkdir()
    hashes = {}
    for s in (0, 1):  # the judged models: each seed's best checkpoint
        (policy_dir / f"dqn-human/seed{s}/best.pt").write_bytes(b"policy %d" % s)
        hashes[s] = file_sha256(policy_dir / f"dqn-human/seed{s}/best.pt")
    (tmp_path / "reports" / "judges.json").write_text(json.dumps({
        f"models/policy/dqn-human/seed{s}": {
            "convlab1": {"complete": 0.5 + 0.1 * s, "model_sha256": hashes[s]},
            "convlab2": {"success": 0.4 + 0.1 * s, "model_sha256": hashes[s]}}
        for s in (0, 1)}))
    return metrics_dir, policy_dir, params, lock


def test_run_folder_records_params_lock_and_revision(tmp_path):
    metrics_dir, policy_dir, params, lock = _project(tmp_path)
    out = tmp_path / "reports"
    state = {"revision": "abc1234", "dirty": True}
    report.run(P, metrics_dir, policy_dir, out, "abc1234", run_files=(params, lock), state=state)
    run = out / "run"
    assert (run / "params.yaml").read_bytes() == params.read_bytes()
    saved_lock = yaml.safe_load((run / "dvc.lock").read_text())
    assert list(saved_lock["stages"]) == ["fetch"]  # the report's own entry left out
    meta = json.loads((run / "provenance.json").read_text())
    assert (meta["report_revision"], meta["dirty"], meta["dvc_lock"]) == ("abc1234", True, True)
    # DVC adds the report's entry after the stage: a second run still writes the same files
    saved = yaml.safe_load(lock.read_text())
    saved["stages"]["report"]["deps"] = [{"path": "metrics/eval", "md5": "cd"}]
    lock.write_text(yaml.safe_dump(saved, sort_keys=False))
    before = {f.name: f.read_bytes() for f in run.iterdir()}
    report.run(P, metrics_dir, policy_dir, out, "abc1234", run_files=(params, lock), state=state)
    assert {f.name: f.read_bytes() for f in run.iterdir()} == before


def test_claims_re_derive_from_the_seed_files(tmp_path):
    metrics_dir, policy_dir, params, lock = _project(tmp_path)
    out = tmp_path / "reports"
    report.run(P, metrics_dir, policy_dir, out, "r", run_files=(params, lock))
    seeds = json.loads((out / "seeds" / "dqn-human.json").read_text())
    assert set(seeds) == {"ours", "convlab1", "convlab2", "summary"}
    assert seeds["convlab1"] == {"0": 0.5, "1": 0.6}
    md = (out / "results.md").read_text()
    assert claims.rederive(out / "seeds", tables.NAMES) == _claims(md)


def test_git_state_of_a_checkout(tmp_path):
    assert provenance.git_state(tmp_path) == {"revision": "unknown", "dirty": None}
    git = ["git", "-c", "user.email=t@t", "-c", "user.name=t"]
    subprocess.run([*git, "init", "-q"], cwd=tmp_path, check=True)
    (tmp_path / "a.txt").write_text("1")
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "r.md").write_text("1")
    subprocess.run([*git, "add", "."], cwd=tmp_path, check=True)
    subprocess.run([*git, "commit", "-qm", "x"], cwd=tmp_path, check=True)
    state = provenance.git_state(tmp_path)
    assert state["dirty"] is False and len(state["revision"]) >= 7
    (tmp_path / "reports" / "r.md").write_text("2")  # the report's own outputs do not count
    assert provenance.git_state(tmp_path)["dirty"] is False
    (tmp_path / "params.yaml").write_text("a: 1")
    subprocess.run([*git, "add", "params.yaml"], cwd=tmp_path, check=True)
    subprocess.run([*git, "commit", "-qm", "p"], cwd=tmp_path, check=True)
    (tmp_path / "params.yaml").write_text("a: 2")  # dvc exp run -S; recorded in reports/run/
    assert provenance.git_state(tmp_path)["dirty"] is False
    (tmp_path / "a.txt").write_text("2")
    assert provenance.git_state(tmp_path)["dirty"] is True


def test_the_committed_claims_re_derive_from_the_committed_seed_values(tmp_path):
    """Once a committed report has reports/seeds/, its Claims section must come out of those
    files alone (the committed files, read through git)."""
    listing = subprocess.run(["git", "ls-files", "reports/seeds"], cwd=REPO, capture_output=True,
                             text=True).stdout.split()
    if not listing:
        pytest.skip("the committed report predates reports/seeds/: nothing to re-derive from")
    for name in listing:
        (tmp_path / Path(name).name).write_text(committed(name))
    assert claims.rederive(tmp_path, tables.NAMES) == _claims(committed("reports/results.md"))


def test_the_run_names_its_machine(tmp_path):
    """provenance.json and one line of results.md name the CPU, the kernel's code path, Python,
    torch, numpy and their BLAS (issue 24 item 10): numbers torch computes move across CPUs."""
    import platform

    from dpwa_cli.agents import kernel
    from dpwa_cli.pipeline import machine

    described = machine.describe()
    assert described["kernel_path"] == kernel.load().code_path() in kernel.PATHS
    assert described["python"] == platform.python_version()
    assert {"cpu", "torch", "torch_blas", "numpy", "numpy_blas"} <= set(described)
    metrics_dir, policy_dir, params, lock = _project(tmp_path)
    out = tmp_path / "reports"
    report.run(P, metrics_dir, policy_dir, out, "r", run_files=(params, lock), machine=described)
    meta = json.loads((out / "run" / "provenance.json").read_text())
    assert meta["machine"] == described
    lines = [ln for ln in (out / "results.md").read_text().splitlines()
             if ln.startswith("Machine: ")]
    assert lines == [f"Machine: {machine.one_line(described)} (`run/provenance.json`; which "
                     "numbers are the same bits on another machine: docs/reference.md)."]
    assert described["kernel_path"] in lines[0] and described["numpy_blas"] in lines[0]


def test_the_cpu_model_is_read_from_cpuinfo(tmp_path):
    from dpwa_cli.pipeline.machine import cpu_model

    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 9654\n")
    assert cpu_model(info) == "AMD EPYC 9654"
    assert cpu_model(tmp_path / "absent") not in ("", None)
