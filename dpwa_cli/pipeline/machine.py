"""What machine a run's numbers come from: CPU model, the compiled kernel's code path, Python,
torch, numpy and their BLAS libraries. The DQN kernel's numbers are the same bits on any CPU;
what torch and numpy's BLAS compute is not, as each picks CPU-specific code at load
(docs/reference.md, "Across machines"), so the report records the machine
(reports/run/provenance.json and a line of results.md)."""

from __future__ import annotations

import platform
import re
from pathlib import Path

from dpwa_cli.errors import DpwaError


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU's model name (Linux's /proc/cpuinfo), else what ``platform`` knows."""
    try:
        for line in cpuinfo.read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Model", "cpu model") and value.strip():
                return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def kernel_path() -> str:
    """The code path the compiled kernel runs here (built first if need be), or why not."""
    from dpwa_cli.agents import kernel

    try:
        return kernel.load().code_path()
    except DpwaError as exc:
        return f"unavailable ({exc})"


def torch_blas() -> str:
    """torch's BLAS as its build configuration names it (e.g. ``mkl 2024.2``)."""
    import torch

    shown = torch.__config__.show()
    name = re.search(r"BLAS_INFO=(\w+)", shown)
    mkl = re.search(r"Math Kernel Library Version ([\w.]+)", shown)
    blas = name.group(1) if name else "unknown"
    return f"{blas} {mkl.group(1)}" if blas == "mkl" and mkl else blas


def numpy_blas() -> str:
    """numpy's BLAS: its name and version from numpy's build configuration."""
    import numpy as np

    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
    except (TypeError, KeyError):  # numpy < 1.26 has no dict mode
        return "unknown"
    return " ".join(str(blas[k]) for k in ("name", "version") if blas.get(k)) or "unknown"


def describe() -> dict[str, str]:
    """The machine, as provenance.json records it."""
    import numpy as np
    import torch

    return {"cpu": cpu_model(), "machine": platform.machine(), "kernel_path": kernel_path(),
            "python": platform.python_version(), "torch": torch.__version__,
            "torch_blas": torch_blas(), "numpy": np.__version__, "numpy_blas": numpy_blas()}


def one_line(machine: dict) -> str:
    """The machine in one line of results.md."""
    return (f"{machine['cpu']} ({machine['machine']}), DQN kernel path {machine['kernel_path']}, "
            f"Python {machine['python']}, torch {machine['torch']} ({machine['torch_blas']}), "
            f"numpy {machine['numpy']} ({machine['numpy_blas']})")
