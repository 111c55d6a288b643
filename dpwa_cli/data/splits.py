"""Which raw ConvLab file serves as each split (train / val / test).

The paper's mapping is the identity. Machines that only have the local mirror (which lacks
``train.json.zip``) use the documented mirror profile: train on ``val.json.zip``, validate and
test on ``test.json.zip``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from dpwa_cli.errors import DpwaError

# The raw split files the manifest knows about.
SPLIT_FILES: tuple[str, ...] = ("train.json.zip", "val.json.zip", "test.json.zip")


@dataclass(frozen=True)
class SplitMap:
    """The raw file (a name in ``SPLIT_FILES``) behind each split."""

    train: str = "train.json.zip"  # file the policy, reward and goal model learn from
    val: str = "val.json.zip"  # file used for model selection
    test: str = "test.json.zip"  # held-out file for final numbers

    def files(self) -> list[str]:
        """The distinct raw files this map needs, in ``SPLIT_FILES`` order."""
        used = {self.train, self.val, self.test}
        return [name for name in SPLIT_FILES if name in used]

    def as_dict(self) -> dict[str, str]:
        """``{"train": ..., "val": ..., "test": ...}``."""
        return {"train": self.train, "val": self.val, "test": self.test}


# The mapping for machines with only the mirror (see ../shared/multiwoz/README.md).
MIRROR_SPLITS = SplitMap(train="val.json.zip", val="test.json.zip", test="test.json.zip")


def from_params(d: dict | None) -> SplitMap:
    """Build a SplitMap from the ``data.splits`` params group; missing keys keep their default."""
    if d is None:
        return SplitMap()
    if not isinstance(d, dict):
        raise DpwaError(f"data.splits: expected a mapping of split -> file, got {type(d).__name__}")
    known = [f.name for f in fields(SplitMap)]
    for key, value in d.items():
        if key not in known:
            raise DpwaError(
                f"data.splits.{key}: unknown split (expected one of {', '.join(known)})"
            )
        if value not in SPLIT_FILES:
            raise DpwaError(
                f"data.splits.{key}: expected one of {', '.join(SPLIT_FILES)}, got {value!r}"
            )
    return SplitMap(**d)


def from_data_params(data: dict) -> SplitMap:
    """Resolve ``data.split_map`` (a profile name) against ``data.split_maps`` in params.yaml.

    The named profiles make the mirror profile a single override: ``-S data.split_map=mirror``.
    """
    name = data.get("split_map", "paper")
    maps = data.get("split_maps") or {"paper": SplitMap().as_dict(), "mirror": MIRROR_SPLITS.as_dict()}
    if not isinstance(maps, dict) or name not in maps:
        known = ", ".join(sorted(maps)) if isinstance(maps, dict) else "none"
        raise DpwaError(f"data.split_map: expected one of {known}, got {name!r}")
    try:
        return from_params(maps[name])
    except DpwaError as exc:
        raise DpwaError(str(exc).replace("data.splits", f"data.split_maps.{name}", 1)) from None
