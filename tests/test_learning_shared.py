"""The learning code's shared ground: the resume fingerprint, the curve writer, the table reader,
and the seeding helpers, as agents/ and reward/ both use them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch

from dpwa_cli import checkpoints, seeding, torch_files
from dpwa_cli.agents.checkpoint import RESUME_FORMAT, RunFiles, load_resume, resume_fingerprint
from dpwa_cli.curves import write_curve
from dpwa_cli.data import tables
from dpwa_cli.errors import DpwaError
from dpwa_cli.multiwoz.state import STATE_DIM
from dpwa_cli.reward.data import load_pairs, load_states

# --------------------------------------------------------------------------- fingerprint


def test_fingerprint_changes_with_every_input() -> None:
    a = np.arange(6, dtype=np.int64)
    w = {"w": torch.ones(3)}
    base = checkpoints.fingerprint({"lr": 0.1, "seed": 0}, [a], w)
    assert base == checkpoints.fingerprint({"seed": 0, "lr": 0.1}, [a.copy()], {"w": torch.ones(3)})
    variants = [
        checkpoints.fingerprint({"lr": 0.2, "seed": 0}, [a], w),
        checkpoints.fingerprint({"lr": 0.1, "seed": 0}, [a.astype(np.int32)], w),  # dtype
        checkpoints.fingerprint({"lr": 0.1, "seed": 0}, [a.reshape(2, 3)], w),  # shape
        checkpoints.fingerprint({"lr": 0.1, "seed": 0}, [a[::-1]], w),  # bytes
        checkpoints.fingerprint({"lr": 0.1, "seed": 0}, [a], {"w": torch.zeros(3)}),
        checkpoints.fingerprint({"lr": 0.1, "seed": 0}, [a], {"v": torch.ones(3)}),
    ]
    assert len({base, *variants}) == len(variants) + 1


def test_load_resume_refuses_another_fingerprint_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "resume.pt"
    assert checkpoints.load_resume(path, "fmt-v1", "abc") is None
    torch_files.save(path, {"format": "fmt-v1", "fingerprint": "abc", "x": 1})
    assert checkpoints.load_resume(path, "fmt-v1", "abc")["x"] == 1
    with pytest.raises(checkpoints.StaleResume) as err:
        checkpoints.load_resume(path, "fmt-v1", "abd")
    msg = str(err.value)
    assert msg.startswith(f"{path}: ") and "different settings" in msg and "\n" not in msg
    with pytest.raises(DpwaError, match=r"resume\.pt: not a fmt-v2 checkpoint"):
        checkpoints.load_resume(path, "fmt-v2", "abc")


@dataclass
class _Config:
    lr: float = 0.1
    sizes: tuple[int, ...] = (4, 2)


def test_agent_resume_uses_the_shared_fingerprint(tmp_path: Path) -> None:
    files = RunFiles(tmp_path)
    identity = {"seed": 3, "human": "0123"}
    fp = resume_fingerprint(_Config(), identity)
    torch_files.save(files.resume, {"format": RESUME_FORMAT, "fingerprint": fp, "frame": 7})
    assert load_resume(files, _Config(), identity)["frame"] == 7
    with pytest.raises(checkpoints.StaleResume, match="resume.pt: saved with different"):
        load_resume(files, _Config(lr=0.2), identity)
    with pytest.raises(checkpoints.StaleResume):
        load_resume(files, _Config(), {**identity, "seed": 4})
    # a payload storing its config and identity (no fingerprint) gets the same verdicts
    torch_files.save(files.resume, {"format": RESUME_FORMAT, "config": {"lr": 0.1, "sizes": (4, 2)},
                                    **identity, "frame": 8})
    assert load_resume(files, _Config(), identity)["frame"] == 8
    with pytest.raises(checkpoints.StaleResume):
        load_resume(files, _Config(sizes=(4, 3)), identity)


# --------------------------------------------------------------------------- curve


def test_write_curve_format(tmp_path: Path) -> None:
    path = tmp_path / "curve.tsv"
    write_curve(path, [])
    assert not path.exists()
    write_curve(path, [{"epoch": 1, "loss": 0.123456789, "auc": float("nan"), "note": None},
                       {"epoch": 2, "loss": 1e-9, "auc": 0.5}])
    assert path.read_text() == "epoch\tloss\tauc\tnote\n1\t0.123457\tnan\t\n2\t1e-09\t0.5\t\n"


# --------------------------------------------------------------------------- table reader


def _write(path: Path, **cols) -> None:
    pq.write_table(pa.table(cols), path)


def _states_col(bits: np.ndarray) -> pa.FixedSizeListArray:
    return pa.FixedSizeListArray.from_arrays(pa.array(bits.reshape(-1), pa.uint8()), STATE_DIM)


def test_read_columns_checks_only_what_it_reads(tmp_path: Path) -> None:
    bits = np.eye(STATE_DIM, dtype=np.uint8)[:3]
    path = tmp_path / "t.parquet"
    _write(path, state=_states_col(bits), action=pa.array([1, 2, 3], pa.int32()))
    table = tables.read(path, columns=["state"])
    assert table.column_names == ["state"]
    assert np.array_equal(tables.states(table), bits) and np.array_equal(load_states(path), bits)
    with pytest.raises(DpwaError, match=r"t\.parquet: expected column domains"):
        tables.read(path, columns=["state", "domains"])
    with pytest.raises(DpwaError, match=r"t\.parquet: no column colour"):
        tables.read(path, columns=["colour"])
    with pytest.raises(DpwaError, match=r"t\.parquet: expected column dialogue_id"):
        tables.read(path)  # the whole schema


def test_read_refuses_wrong_types_nulls_and_non_bits(tmp_path: Path) -> None:
    bits = np.eye(STATE_DIM, dtype=np.uint8)[:2]
    doms = pa.array([["hotel"], []], pa.list_(pa.string()))
    wide = tmp_path / "wide.parquet"
    _write(wide, state=_states_col(bits), action=pa.array([1, 2], pa.int64()), domains=doms)
    with pytest.raises(DpwaError, match=r"wide\.parquet: expected column action of type int32"):
        load_pairs(wide)
    nulls = tmp_path / "nulls.parquet"
    _write(nulls, state=_states_col(bits), action=pa.array([1, None], pa.int32()), domains=doms)
    with pytest.raises(DpwaError, match=r"nulls\.parquet: column action: 1 null rows"):
        load_pairs(nulls)
    twos = tmp_path / "twos.parquet"
    _write(twos, state=_states_col(bits * 2), action=pa.array([1, 2], pa.int32()), domains=doms)
    with pytest.raises(DpwaError, match=r"twos\.parquet: column state: expected 0/1 bits"):
        load_pairs(twos)
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"not parquet")
    with pytest.raises(DpwaError, match=r"junk\.parquet: not a readable Parquet file"):
        load_states(junk)
    with pytest.raises(DpwaError, match=r"missing\.parquet: table not found"):
        load_states(tmp_path / "missing.parquet")


# --------------------------------------------------------------------------- seeding


def test_seeding_streams_are_reproducible_and_distinct() -> None:
    a, b = seeding.torch_generator(5), seeding.torch_generator(5)
    assert torch.equal(torch.rand(4, generator=a), torch.rand(4, generator=b))
    assert np.array_equal(seeding.numpy_rng(5, 1).random(4), seeding.numpy_rng(5, 1).random(4))
    assert not np.array_equal(seeding.numpy_rng(5, 1).random(4), seeding.numpy_rng(5, 2).random(4))
    before = torch.random.get_rng_state()
    with seeding.seeded_init(0):
        first = torch.rand(3)
    with seeding.seeded_init(0):
        assert torch.equal(torch.rand(3), first)
    assert torch.equal(torch.random.get_rng_state(), before)  # the global RNG is restored
