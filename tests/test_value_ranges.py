"""Every seed and count is checked against the range its consumer takes, and a damaged
``reports/seeds/`` file is named (issue 24 item 7): a seed of 2**64 passed the params check and
``--seeds``, then torch's ``manual_seed`` overflowed in the stage, after DVC had deleted its
outputs; ``claims.rederive`` raised a bare JSONDecodeError/KeyError."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from typer.testing import CliRunner

from dpwa_cli import params_schema
from dpwa_cli.cli import app
from dpwa_cli.errors import DpwaError
from dpwa_cli.params import load
from dpwa_cli.report import claims
from dpwa_cli.seeding import torch_generator
from tests.helpers import repo_params

runner = CliRunner()


def test_the_bounds_are_the_consumers_own() -> None:
    torch_generator(params_schema.SEED_MAX)  # the largest seed torch takes ...
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(params_schema.SEED_MAX)
    for too_big in (params_schema.SEED_MAX + 1,):  # ... and one past it
        with pytest.raises((ValueError, RuntimeError, OverflowError)):
            torch.Generator().manual_seed(too_big)
    top_base = params_schema.SEED_MAX - params_schema.BASE_SEED_OFFSET
    torch_generator(top_base + params_schema.BASE_SEED_OFFSET)  # the GAN's last stream
    assert params_schema.INT64_MAX == np.iinfo(np.int64).max
    old = torch.get_num_threads()
    try:
        with pytest.raises((ValueError, RuntimeError, OverflowError)):
            torch.set_num_threads(params_schema.THREADS_MAX + 1)
    finally:
        torch.set_num_threads(old)


def _params_file(tmp_path: Path, key: str, value) -> Path:
    p = repo_params()
    group, name = key.rsplit(".", 1)
    node = p
    for part in group.split("."):
        node = node[part]
    node[name] = value
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(p))
    return path


@pytest.mark.parametrize(("key", "value", "message"), [
    ("base.seed", 2**64, "params.yaml: base.seed: expected a non-negative integer of at most "
     "18446744073709551613 (torch's manual_seed takes at most 2**64 - 1 and the reward GAN "
     "adds 2), got 18446744073709551616"),
    ("train.seeds", [0, 2**64], "params.yaml: train.seeds: seed 18446744073709551616: expected "
     "at most 18446744073709551615"),
    ("train.seeds", 2**63, "params.yaml: train.seeds: expected a count of at most "
     "9223372036854775807"),
    ("dqn.threads", 2**31, "params.yaml: dqn.threads: expected a positive integer of at most "
     "2147483647 (torch.set_num_threads takes a C int), got 2147483648"),
    ("train.frames", 2**63, "params.yaml: train.frames: expected a positive integer of at most "
     "9223372036854775807 (counts are 64-bit integers in numpy and torch)"),
    ("evaluate.dialogues", 10**30, "params.yaml: evaluate.dialogues: expected a positive "
     "integer of at most 9223372036854775807"),
])
def test_a_value_past_its_consumers_range_is_refused(tmp_path: Path, key: str, value,
                                                     message: str) -> None:
    with pytest.raises(DpwaError) as err:
        load(_params_file(tmp_path, key, value), pipeline=True, where="params.yaml")
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


@pytest.mark.parametrize(("key", "value"), [
    ("base.seed", 2**64 - 3), ("train.seeds", [2**64 - 1]), ("dqn.threads", 2**31 - 1),
    ("train.frames", 2**63 - 1)])
def test_the_largest_value_each_consumer_takes_passes(tmp_path: Path, key: str, value) -> None:
    load(_params_file(tmp_path, key, value), pipeline=True)


def test_train_seeds_option_past_torchs_range_is_one_line(tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(repo_params()))
    result = runner.invoke(app, ["train", "--agent", "dqn", "--reward", "human", "--seeds",
                                 str(2**64), "--frames", "100", "--params", str(params),
                                 "--out", str(tmp_path / "runs")])
    assert result.exit_code == 1, result.output
    assert result.output.startswith("error: --seeds '18446744073709551616': seed ")
    assert "expected at most 18446744073709551615" in result.output
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(("args", "needle"), [
    (["--turn-timeout", "1e300"], "--turn-timeout"),
    (["--turn-timeout", "nan"], "--turn-timeout"),
])
def test_a_turn_timeout_no_thread_can_wait_is_refused(args: list[str], needle: str) -> None:
    result = runner.invoke(app, ["simulate", "--agent", "os:getcwd", "--dialogues", "1", *args])
    assert result.exit_code != 0 and needle in result.output
    assert "Traceback" not in result.output


def _seeds_dir(tmp_path: Path, text: str) -> Path:
    d = tmp_path / "seeds"
    d.mkdir()
    good = {"ours": {"0": 0.5, "1": 0.6}, "summary": {"mean": 0.55, "std": 0.05}}
    (d / "dqn-gan-vae.json").write_text(json.dumps(good))
    (d / "dqn-human.json").write_text(text)
    return d


@pytest.mark.parametrize(("text", "needle"), [
    ('{"ours": {"0": 0.5', "dqn-human.json: not a readable JSON file"),
    ('[1, 2]', "dqn-human.json: expected an object of measure -> {seed: value}, got list"),
    ('{"ours": {"0": 0.5}, "summary": {"mean": 0.5}}', "dqn-human.json: summary: expected "
     "{mean: number, std: number}"),
    ('{"ours": [0.5, 0.6]}', "dqn-human.json: ours: expected an object of seed -> value"),
    ('{"ours": {"zero": 0.5}}', "dqn-human.json: ours.zero: expected a seed number"),
    ('{"ours": {"0": "high"}}', "dqn-human.json: ours.0: expected a seed number -> a finite "
     "number"),
])
def test_rederive_names_the_damaged_seeds_file(tmp_path: Path, text: str, needle: str) -> None:
    with pytest.raises(DpwaError) as err:
        claims.rederive(_seeds_dir(tmp_path, text))
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_rederive_reads_sound_files(tmp_path: Path) -> None:
    section = claims.rederive(_seeds_dir(tmp_path, '{"ours": {"0": 0.4, "1": 0.5}}'))
    assert section.startswith("## ") or "claim" in section
