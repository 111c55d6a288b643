"""The fetch stage's configuration: which raw MultiWOZ files to place, from where (mirror copy or
download).

Reads the `data` params group:
    data.source       mirror | url              (default: mirror)
    data.mirror_dir   path, relative to params.yaml's directory (default: ../shared/multiwoz);
                      the DPWA_MIRROR environment variable (an absolute path, or relative to the
                      working directory) overrides it; ignored when data.source is url
    data.split_map    profile name (paper | mirror) selecting data.split_maps.<name>.{train,val,test}
Fetches the split files named by the map, da_slot_cnt.json and the seven DB files.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from dpwa_cli import params_schema
from dpwa_cli.data import splits as split_map
from dpwa_cli.data.fetch import SOURCES, FetchConfig, required_files
from dpwa_cli.errors import DpwaError

DEFAULT_MIRROR = "../shared/multiwoz"


def config_from_params(params_path: Path) -> FetchConfig:
    """Build the FetchConfig from params.yaml's `data` group (and DPWA_MIRROR)."""
    try:
        params = yaml.safe_load(params_path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise DpwaError(
            f"{params_path}: cannot read params ({' '.join(str(exc).split())})"
        ) from None
    params_schema.validate(params, str(params_path))
    data = params.get("data") or {}
    if not isinstance(data, dict):
        raise DpwaError(f"{params_path}: data: expected a mapping")
    source = data.get("source", "mirror")
    if source not in SOURCES:
        raise DpwaError(f"data.source: expected one of {', '.join(SOURCES)}, got {source!r}")
    splits = split_map.from_data_params(data)
    mirror_dir = _mirror_dir(params_path, data)
    if source == "mirror" and mirror_dir.is_dir():
        for name in splits.files():
            if not (mirror_dir / name).is_file():
                raise DpwaError(
                    f"data.split_map: {name} is not in the mirror {mirror_dir}; use the mirror "
                    "profile (-S data.split_map=mirror) or data.source: url"
                )
    return FetchConfig(source=source, mirror_dir=mirror_dir, files=required_files(splits))


def _mirror_dir(params_path: Path, data: dict) -> Path:
    """DPWA_MIRROR (relative to the working directory), else data.mirror_dir (relative to params)."""
    if os.environ.get("DPWA_MIRROR"):
        return Path(os.environ["DPWA_MIRROR"]).resolve()
    return (params_path.resolve().parent / str(data.get("mirror_dir", DEFAULT_MIRROR))).resolve()
