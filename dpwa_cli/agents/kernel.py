"""The learners' compiled kernel (``_qkernel.c``), built from its source on first use into a
per-user cache and loaded from there.

A build is named by the hash of the source, the compiler command, its flags and the Python ABI,
so it is never inside a folder a DVC stage hashes (a rebuild elsewhere changes no stage), a
changed source can never load an older build, and a DVC temporary copy (``dvc exp run --temp``,
``--queue``) finds the build or makes it. The cache is ``$DPWA_KERNEL_CACHE``, else
``$XDG_CACHE_HOME/dpwa/kernels``, else ``~/.cache/dpwa/kernels``. ``path`` builds one code path
alone (``avx512f``, ``avx2``, ``default``) where the default build picks one at load time
(target_clones), so tests can compare their bits (docs/fast-learner.md).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.machinery
import importlib.util
import os
import shlex
import subprocess
import sys
import sysconfig
from pathlib import Path
from types import ModuleType

from dpwa_cli.errors import DpwaError

SOURCE = Path(__file__).with_name("_qkernel.c")
#: no FMA contraction and no reassociation, so the numbers do not depend on the vector width
FLAGS = ("-O3", "-fno-math-errno", "-ffp-contract=off", "-fPIC", "-shared")
#: the code paths a build may hold alone (``DPWA_ONE_PATH``); "clones" holds all three
PATHS = {"clones": None, "avx512f": 2, "avx2": 1, "default": 0}
MODULE = "_qkernel"


def source_sha(source: Path = SOURCE) -> str:
    """sha256 of the kernel's source file (what a build embeds as ``source_sha``)."""
    try:
        return hashlib.sha256(source.read_bytes()).hexdigest()
    except OSError as exc:
        raise DpwaError(f"{source}: cannot read the kernel's source ({exc.strerror})") from None


def compiler() -> list[str]:
    """The C compiler command: ``$CC``, else the one Python was built with, else ``cc``."""
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    return shlex.split(cc)


def cache_root() -> Path:
    """The per-user folder holding the builds."""
    if os.environ.get("DPWA_KERNEL_CACHE"):
        return Path(os.environ["DPWA_KERNEL_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dpwa" / "kernels"


def _command(path: str, sha: str) -> list[str]:
    """The build command's compiler and flags (no file names): what names the build."""
    defines = [f'-DDPWA_SOURCE_SHA="{sha}"']
    if PATHS[path] is not None:
        defines.append(f"-DDPWA_ONE_PATH={PATHS[path]}")
    extra = ["-undefined", "dynamic_lookup"] if sys.platform == "darwin" else []
    return [*compiler(), *FLAGS, *extra, *defines, f"-I{sysconfig.get_paths()['include']}"]


def build_file(path: str = "clones", source: Path = SOURCE) -> Path:
    """Where the build of ``source`` for code path ``path`` lives in the cache."""
    if path not in PATHS:
        raise DpwaError(f"kernel code path: expected one of {', '.join(PATHS)}, got {path!r}")
    sha = source_sha(source)
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    key = hashlib.sha256("\0".join([sha, suffix, *_command(path, sha)]).encode()).hexdigest()
    return cache_root() / f"{key[:24]}-{path}" / f"{MODULE}{suffix}"


def compile_to(target: Path, path: str = "clones", source: Path = SOURCE,
               sha: str | None = None) -> Path:
    """Compile ``source`` (embedding ``sha``, default its own hash) for ``path`` into
    ``target``: under a temporary name beside it, renamed when complete, so a concurrent
    process never loads half a file. A failing compiler is one DpwaError with its first error."""
    command = _command(path, sha or source_sha(source))
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DpwaError(f"{target.parent}: cannot create the kernel cache ({exc.strerror}); "
                        "set DPWA_KERNEL_CACHE to a writable folder") from None
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        with _spinner(f"building the compiled kernel ({path}) into {target.parent}"):
            done = subprocess.run([*command, str(source), "-o", str(tmp)], capture_output=True,
                                  text=True, timeout=600, check=False)
    except (OSError, subprocess.SubprocessError) as exc:
        raise DpwaError(f"{source}: cannot build the compiled kernel: `{command[0]}` did not run "
                        f"({exc}); install a C compiler or set CC") from None
    if done.returncode != 0:
        tmp.unlink(missing_ok=True)
        lines = [ln for ln in done.stderr.splitlines() if "error" in ln] or \
            done.stderr.strip().splitlines() or [f"exit status {done.returncode}"]
        raise DpwaError(f"{source}: cannot build the compiled kernel with `{command[0]}`: "
                        f"{lines[0].strip()}")
    os.replace(tmp, target)
    return target


def _spinner(text: str):
    """A transient spinner on a terminal's stderr (a build takes a few seconds), else nothing."""
    if not sys.stderr.isatty():
        return contextlib.nullcontext()
    from rich.console import Console

    return Console(stderr=True).status(text)


@functools.cache
def load(path: str = "clones") -> ModuleType:
    """The kernel module for code path ``path``, built first if the cache has no build of the
    current source; a build whose embedded hash is not the source's is a DpwaError saying how
    to replace it."""
    target = build_file(path)
    if not target.is_file():
        compile_to(target, path)
    spec = importlib.util.spec_from_file_location(
        f"dpwa_cli.agents.{MODULE}", target,
        loader=importlib.machinery.ExtensionFileLoader(f"dpwa_cli.agents.{MODULE}", str(target)))
    try:
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except ImportError as exc:
        raise DpwaError(f"{target}: cannot load the compiled kernel ({exc}); delete it and the "
                        "next run rebuilds it") from None
    built, sha = getattr(module, "source_sha", "unknown"), source_sha()
    missing = [f for f in ("train_round", "hidden", "greedy", "adam", "rmsprop", "code_path")
               if not hasattr(module, f)]
    if built != sha or missing:
        raise DpwaError(f"{target}: the compiled kernel was built from other source than "
                        f"{SOURCE.name} (built from {built[:12]}, source {sha[:12]}); delete it "
                        "and the next run rebuilds it")
    return module
