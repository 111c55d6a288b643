"""``dvc.yaml`` agrees with the house plan (``dpwa_cli.layout``): the same pairs, reward models,
baselines and artifact paths; each stage passes the paths it writes; no execution setting can
re-run a stage. Also the test tree's own plan: no test module imports another."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
import yaml

from dpwa_cli import layout as plan
from dpwa_cli.layout import Layout, rel

REPO = Path(__file__).resolve().parents[1]
LAYOUT = Layout(Path("."))  # dvc.yaml's paths are relative to the project root
EVALUATOR = "dpwa_cli/multiwoz/evaluator.py"  # the code of r_Human, a pair's reward without a model


@pytest.fixture(scope="module")
def dvc() -> dict:
    return yaml.safe_load((REPO / "dvc.yaml").read_text(encoding="utf-8"))


def _pairs_table() -> dict:
    """The ``pairs`` vars dvc.yaml imports (its ``vars: [pairs.yaml]``)."""
    return yaml.safe_load((REPO / "pairs.yaml").read_text(encoding="utf-8"))["pairs"]


def _path(p: Path) -> str:
    return rel(p, LAYOUT.root)


def _instances(dvc: dict, name: str) -> list[tuple[dict, dict]]:
    """Each concrete stage of ``name``: (its definition, the ``key``/``item`` values it is
    interpolated with; empty for a plain stage)."""
    stage = dvc["stages"][name]
    if "foreach" not in stage:
        return [(stage, {})]
    items = stage["foreach"]
    if items == "${pairs}":
        items = _pairs_table()
    if isinstance(items, dict):
        return [(stage["do"], {"key": k, "item": v}) for k, v in items.items()]
    return [(stage["do"], {"item": v}) for v in items]


def _fill(text: str, names: dict) -> str:
    """Interpolate ``${key}``, ``${item}`` and ``${item.<field>[.<field>]}``."""
    def one(m: re.Match) -> str:
        head, *fields = m.group(1).split(".")
        if head not in names:
            return m.group(0)  # a params reference, e.g. ${train.monitor_reward}
        value = names[head]
        for field in fields:  # ${item.inputs.reward}
            value = value[field]
        return str(value)

    return re.sub(r"\$\{([^}]+)\}", one, text)


def _names(entries: list) -> list[str]:
    """The paths of a deps/outs/params list (an entry may be a one-key mapping of options)."""
    return [next(iter(e)) if isinstance(e, dict) else e for e in entries or []]


def test_pair_stages_are_the_pairs_tables_rows_in_order(dvc: dict) -> None:
    assert dvc["vars"] == ["pairs.yaml"]
    assert tuple(_pairs_table()) == plan.PAIRS
    assert tuple(n["key"] for _, n in _instances(dvc, "train")) == plan.PAIRS
    assert tuple(n["key"] for _, n in _instances(dvc, "evaluate")) == plan.PAIRS
    assert tuple(dvc["stages"]["baseline"]["foreach"]) == plan.BASELINES
    assert tuple(dvc["stages"]["autoencoder"]["foreach"]) == plan.ENCODERS


def test_reward_stages_are_the_layouts_reward_models(dvc: dict) -> None:
    stages = dvc["stages"]["reward"]["foreach"]
    assert set(stages) == set(plan.REWARD_MODEL_NAMES)
    for name, item in stages.items():
        assert name.startswith(f"gan-{item['enc']}-"), name  # the encoder its name says
    assert set(plan.REWARD_MODELS.values()) <= set(stages)


def test_each_pairs_inputs_are_its_reward_and_start() -> None:
    """A row's two dvc.yaml inputs are the reward model its reward names (or r_Human's code)
    and its algorithm's start (PPO family: the warm start; DQN: the network's code)."""
    from dpwa_cli.agents import registry

    for pair, row in plan.PAIR_ROWS.items():
        spec, inputs = registry.pair_from_name(pair), dict(row.inputs)
        assert set(inputs) == {"reward", "start"}, pair
        if spec.reward_model:
            assert inputs["reward"] == _path(LAYOUT.reward_model(plan.REWARD_MODELS[spec.reward_model]))
        else:
            assert inputs["reward"] == EVALUATOR, pair
        if spec.needs_init_policy:
            assert inputs["start"] == _path(LAYOUT.pretrain_dir), pair
        else:
            assert (REPO / inputs["start"]).is_file(), pair
        assert spec.algorithm in registry.ALGORITHMS, pair
    assert (REPO / EVALUATOR).is_file()


def test_stage_outputs_are_the_layouts_paths(dvc: dict) -> None:
    """Every output of dvc.yaml is the path the layout gives it."""
    expected = {
        "params": lambda n: [LAYOUT.params_check],
        "fetch": lambda n: [LAYOUT.raw_dir],
        "preprocess": lambda n: [LAYOUT.processed_dir, LAYOUT.preprocess_metrics],
        "vocab": lambda n: [LAYOUT.vocab_dir, LAYOUT.data_metrics],
        "goals": lambda n: [LAYOUT.goals_dir],
        "autoencoder": lambda n: [LAYOUT.autoencoder(n["item"]),
                                  LAYOUT.autoencoder_metrics(n["item"])],
        "reward": lambda n: [LAYOUT.reward_model(n["key"]),
                             LAYOUT.reward_dir(n["key"]) / "checkpoint.pt",
                             LAYOUT.reward_metrics(n["key"])],
        "pretrain": lambda n: [LAYOUT.pretrain_dir, LAYOUT.pretrain_metrics],
        "transfer": lambda n: [LAYOUT.transfer_metrics],
        "train": lambda n: [LAYOUT.pair_dir(n["key"]), LAYOUT.train_metrics(n["key"])],
        "evaluate": lambda n: [LAYOUT.eval_metrics(n["key"]), LAYOUT.dialogue_table(n["key"])],
        "baseline": lambda n: [LAYOUT.eval_metrics(n["item"]), LAYOUT.dialogue_table(n["item"])],
    }
    assert set(dvc["stages"]) == {*expected, "report"}
    for name, paths in expected.items():
        for stage, names in _instances(dvc, name):
            outs = [_fill(o, names) for o in _names(stage["outs"])]
            assert outs == [_path(p) for p in paths(names)], (name, names)
    for stage, names in _instances(dvc, "reward"):
        plots = [_fill(o, names) for o in _names(stage["plots"])]
        assert plots == [_path(LAYOUT.reward_plot(names["key"]))]
    report = dvc["stages"]["report"]
    for out in _names(report["outs"]) + _names(report["metrics"]):
        assert Path(out).parent == Path(_path(LAYOUT.reports_dir)), out
    assert _path(LAYOUT.eval_dir) in report["deps"] and _path(LAYOUT.policy_dir) in report["deps"]


def test_report_reads_the_committed_judges_file(dvc: dict) -> None:
    """The judges' results are an input of the report stage, passed to it; DVC refuses a missing
    dependency, so the file is committed (an empty ``{}`` when nothing is judged)."""
    report, judges = dvc["stages"]["report"], _path(LAYOUT.judges)
    assert judges in report["deps"]
    assert f"--judges {judges}" in report["cmd"]
    tracked = subprocess.run(["git", "ls-files", "--error-unmatch", judges], cwd=REPO,
                             capture_output=True, check=False)
    assert tracked.returncode == 0 or not (REPO / ".git").exists(), f"{judges} not committed"


def test_every_stage_cmd_passes_its_outputs(dvc: dict) -> None:
    """Each output (or the folder holding it) follows an option in the stage's command, so no
    stage writes a path of its own choosing."""
    for name in dvc["stages"]:
        for stage, names in _instances(dvc, name):
            tokens = _fill(stage["cmd"], names).split()
            passed = {tokens[i + 1] for i, t in enumerate(tokens[:-1]) if t.startswith("--")}
            for out in _names(stage.get("outs")) + _names(stage.get("metrics")) + \
                    _names(stage.get("plots")):
                out = Path(_fill(out, names))
                assert {out.as_posix(), *(p.as_posix() for p in out.parents)} & passed, \
                    f"{name} {names}: {out} not passed in {' '.join(tokens)}"


def test_every_stage_runs_its_script_and_depends_on_its_code(dvc: dict) -> None:
    for name in dvc["stages"]:
        for stage, names in _instances(dvc, name):
            cmd = _fill(stage["cmd"], names).split()
            assert cmd[:2] == ["python", "-m"] and cmd[2].startswith("stages."), name
            module = cmd[2].removeprefix("stages.")
            deps = [_fill(d, names) for d in _names(stage["deps"])]
            assert f"stages/{module}.py" in deps and f"dpwa_cli/pipeline/{module}.py" in deps, name
            for dep in deps:  # the code it depends on exists (a moved module is followed)
                if dep.startswith(("dpwa_cli/", "stages/")):
                    assert (REPO / dep).exists(), f"{name}: dependency {dep} does not exist"


def test_no_stage_depends_on_execution_settings_or_a_whole_train_group(dvc: dict) -> None:
    """``execution`` says how seeds run, never what they compute; naming a whole ``train`` group
    would re-run every stage for an execution-only change of it."""
    for name in dvc["stages"]:
        for stage, names in _instances(dvc, name):
            for key in (_fill(k, names) for k in _names(stage.get("params"))):
                assert key.split(".")[0] != "execution", (name, key)
                assert key != "train", (name, key)


def test_no_test_module_imports_another() -> None:
    """Tests share their worlds through conftest.py, tests/helpers.py and tests/fixtures/, so a
    module runs alone and no test is collected twice. (``tests/test_layers.py`` checks that
    nothing imports the ``stages`` scripts.)"""
    pattern = re.compile(r"^\s*(?:from\s+tests\.test_\w+\s+import|import\s+tests\.test_)|"
                         r"[\"']tests\.test_\w+[\"']", re.MULTILINE)
    offenders = [f.name for f in sorted((REPO / "tests").rglob("*.py"))
                 if pattern.search(f.read_text(encoding="utf-8"))]
    assert offenders == []


def test_transfer_stage_scores_the_layouts_transfer_models(dvc: dict) -> None:
    stage = dvc["stages"]["transfer"]
    tokens = stage["cmd"].split()
    start = tokens.index("--models") + 1
    models = tokens[start:start + len(plan.TRANSFER_REWARD_MODELS)]
    assert models == [_path(LAYOUT.reward_model(n)) for n in plan.TRANSFER_REWARD_MODELS]
    assert set(models) <= set(_names(stage["deps"]))
    assert set(plan.TRANSFER_REWARD_MODELS) <= set(plan.REWARD_MODEL_NAMES)
    assert _path(LAYOUT.transfer_metrics) in _names(dvc["stages"]["report"]["deps"])


def test_params_stage_comes_first_and_every_stage_waits_for_it(dvc: dict) -> None:
    """DVC deletes a stage's outputs before running it, so params.yaml is checked whole by the
    ``params`` stage, which every other stage depends on (a refused file runs no stage)."""
    check = _path(LAYOUT.params_check)
    first = dvc["stages"][plan.PARAMS_STAGE]
    assert "params.yaml" in first["deps"] and "dpwa_cli/params_schema.py" in first["deps"]
    assert first["outs"] == [{check: {"cache": False, "persist": True}}]
    for name in dvc["stages"]:
        if name == plan.PARAMS_STAGE:
            continue
        for stage, _ in _instances(dvc, name):
            assert check in _names(stage["deps"]), name


def test_pipeline_keys_are_the_keys_dvc_yaml_reads(dvc: dict) -> None:
    """``params_schema.PIPELINE_KEYS`` (what the params stage requires) = every key a stage
    lists or interpolates, so a missing one is named before any stage runs."""
    from dpwa_cli.params_schema import PIPELINE_KEYS

    keys = set(re.findall(r"\$\{((?!item|key)[a-z_]+\.[a-z_.]+)\}", (REPO / "dvc.yaml").read_text()))
    for name in dvc["stages"]:
        for stage, names in _instances(dvc, name):
            keys |= {_fill(k, names) for k in _names(stage.get("params"))}
    assert keys == set(PIPELINE_KEYS)


def test_results_that_cost_a_run_are_cached(dvc: dict) -> None:
    """The evaluate, baseline and train stages' metrics are in DVC's cache, so `dvc checkout`
    restores them (a plain output, once deleted, is gone)."""
    for name in ("train", "evaluate", "baseline"):
        for stage, _ in _instances(dvc, name):
            for out in stage["outs"]:
                if isinstance(out, dict):
                    (path, options), = out.items()
                    assert options.get("cache", True), (name, path)


def test_stage_scripts_take_only_what_dvc_yaml_passes(dvc: dict) -> None:
    """A stage script's options are those its dvc.yaml commands pass (and ``--params``): no
    residual option (``--seeds``, ``--workers``, ``--threads``) can change what a stage
    computes behind params.yaml's back."""
    import ast

    passed: dict[str, set[str]] = {}
    for name in dvc["stages"]:
        for stage, names in _instances(dvc, name):
            tokens = _fill(stage["cmd"], names).split()
            passed.setdefault(tokens[2], set()).update(t for t in tokens if t.startswith("--"))
    for module, options in passed.items():
        tree = ast.parse((REPO / (module.replace(".", "/") + ".py")).read_text())
        declared = {node.args[0].value for node in ast.walk(tree)
                    if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "add_argument"
                    and node.args and isinstance(node.args[0], ast.Constant)}
        assert declared | {"--params"} <= options | {"--params"}, (module, declared - options)
        assert declared, module


def test_every_output_is_persistent(dvc: dict) -> None:
    """DVC deletes a stage's non-persistent outputs before it runs the command, on every path
    (``--single-item`` and ``--downstream`` skip the params stage), so every output is
    ``persist: true``: a stage that refuses its params leaves them as they were."""
    for name in dvc["stages"]:
        for stage, names in _instances(dvc, name):
            for section in ("outs", "metrics", "plots"):
                for out in stage.get(section) or []:
                    options = next(iter(out.values())) if isinstance(out, dict) else {}
                    assert options.get("persist") is True, (name, names.get("key"), out)
