"""How far training is, read from what the trainers already write (docs/design.md §2).

A seed's ``curve.tsv`` gets a row at every evaluation (frames, success, ...) and is rewritten
atomically, and ``last.pt`` appears when the seed finishes; nothing here writes a file, so
watching cannot change a result. :class:`SeedWatch` shows per-seed progress while a train stage
runs (rich bars on a terminal, a plain line at a low rate otherwise); :func:`run_status` is
``dpwa status``'s table of every pair (seeds done, in flight, waiting) with an ETA for the run.

Rates: the watch measures frames/s between the evaluations it sees; ``dpwa status`` (a one-shot
look from another terminal) takes the two evaluations whose times the files keep: the latest
(``curve.tsv``'s time) and the best so far (``best.pt``'s time, written at that evaluation).
"""

from __future__ import annotations

import csv
import math
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn
from rich.table import Table

from dpwa_cli.agents.checkpoint import better
from dpwa_cli.layout import BEST_FILE, CURVE_FILE, LAST_FILE


@dataclass(frozen=True)
class SeedState:
    """One seed as its files show it: ``frames`` of its latest evaluation (None: not started),
    its success there, whether it finished its ``budget``, and frames/s if two evaluation times
    are known."""

    seed: int
    budget: int
    frames: int | None = None
    success: float | None = None
    done: bool = False
    updated: float | None = None
    rate: float | None = None

    @property
    def state(self) -> str:
        return "done" if self.done else "waiting" if self.frames is None else "in flight"

    @property
    def remaining(self) -> int:
        return 0 if self.done else self.budget - (self.frames or 0)


def _number(text: str | None) -> float | None:
    try:
        value = float(text) if text not in (None, "") else None
    except ValueError:
        return None
    return value if value is None or math.isfinite(value) else None


def read_curve(path: Path) -> list[dict[str, float | None]]:
    """The rows of a seed's curve.tsv as numbers ([] when absent or unreadable: a look never
    fails on a file being replaced)."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f, delimiter="\t"))
    except (OSError, csv.Error, UnicodeDecodeError):
        return []
    return [{k: _number(v) for k, v in row.items() if k} for row in rows]


def _mtime(path: Path) -> float | None:
    try:
        return path.stat().st_mtime
    except OSError:
        return None


def read_seed(seed_dir: Path, seed: int, budget: int) -> SeedState:
    """The state of the seed training into ``seed_dir`` toward ``budget`` frames."""
    rows = [r for r in read_curve(seed_dir / CURVE_FILE) if r.get("frames") is not None]
    if not rows:
        return SeedState(seed, budget)
    frames = int(rows[-1]["frames"])
    updated = _mtime(seed_dir / CURVE_FILE)
    done = frames >= budget and (seed_dir / LAST_FILE).exists()
    best = None
    for row in rows:  # the trainer's own rule picks the row best.pt was written at
        rank = {"success": row.get("success"), "return": row.get("return") or -math.inf}
        if better(rank, best):
            best, best_frames = rank, int(row["frames"])
    best_time = _mtime(seed_dir / BEST_FILE)
    rate = None
    if best is not None and updated is not None and best_time is not None \
            and frames > best_frames and updated > best_time:
        rate = (frames - best_frames) / (updated - best_time)
    return SeedState(seed, budget, frames, rows[-1].get("success"), done, updated, rate)


@dataclass(frozen=True)
class PairStatus:
    """The seeds of one pair."""

    pair: str
    seeds: tuple[SeedState, ...]

    def of(self, state: str) -> list[SeedState]:
        return [s for s in self.seeds if s.state == state]


def pair_status(pair: str, seed_dirs: Mapping[int, Path], budget: int) -> PairStatus:
    """Every seed of ``pair`` (seed -> the directory it trains into) toward ``budget``."""
    return PairStatus(pair, tuple(read_seed(d, s, budget) for s, d in sorted(seed_dirs.items())))


def run_eta(pairs: Sequence[PairStatus], workers: int = 1
            ) -> tuple[int, float | None, float | None]:
    """(frames left, measured frames/s, seconds left) of a run: the frames its unfinished seeds
    still need over the summed rate of the seeds in flight (they run side by side); with none
    in flight (between stages), over ``workers`` seeds at the finished seeds' mean rate; with
    no rate measured, None."""
    left = sum(s.remaining for p in pairs for s in p.seeds)
    rates = [s.rate for p in pairs for s in p.of("in flight") if s.rate]
    rate = sum(rates) if rates else None
    if rate is None:
        finished = [s.rate for p in pairs for s in p.of("done") if s.rate]
        rate = sum(finished) / len(finished) * workers if finished else None
    return left, rate, (left / rate if rate else (0.0 if left == 0 else None))


def duration(seconds: float | None) -> str:
    """``1h02m`` / ``3m05s`` / ``12s``; ``—`` when unknown."""
    if seconds is None or not math.isfinite(seconds):
        return "—"
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


def _success(value: float | None) -> str:
    return "—" if value is None else f"{value:.3f}"


def status_table(pairs: Sequence[PairStatus], workers: int = 1) -> Table:
    """``dpwa status``'s table: a row per pair, and the run's ETA in the caption (``workers``:
    how many seeds run side by side, for :func:`run_eta`)."""
    table = Table("pair", "done", "in flight (seed: frames, success)", "waiting", "ETA",
                  title="training progress (from the seeds' curves)")
    for p in pairs:
        flight = [s for s in p.of("in flight")]
        table.add_row(
            p.pair, f"{len(p.of('done'))}/{len(p.seeds)}",
            ", ".join(f"{s.seed}: {s.frames:,}/{s.budget:,} {_success(s.success)}"
                      for s in flight) or "—",
            str(len(p.of("waiting"))) if p.of("waiting") else "—",
            duration(max((s.remaining / s.rate for s in flight if s.rate), default=None))
            if flight else ("done" if not p.of("waiting") else "—"))
    left, rate, eta = run_eta(pairs, workers)
    total = sum(s.budget for p in pairs for s in p.seeds)
    table.caption = (f"run: {total - left:,} of {total:,} frames; "
                     + ("done" if left == 0 else
                        f"{rate:,.0f} frames/s measured; ETA {duration(eta)}" if rate else
                        "no rate measured yet (ETA —)"))
    return table


@dataclass
class _Seen:
    first: tuple[float, int] | None = None
    last: tuple[float, int] | None = None
    reported: bool = False
    printed: int | None = None  # the frames of its last plain line


@dataclass
class SeedWatch:
    """Per-seed progress of a running train stage, polled from the seeds' files every
    ``poll`` seconds in a thread of its own: rich bars on a terminal; else, every
    ``plain_every`` seconds, a plain line per seed that moved since its last line, and one when
    a seed finishes. Use as a context manager
    around the training."""

    label: str
    seed_dirs: Mapping[int, Path]
    budget: int
    poll: float = 2.0
    plain_every: float = 60.0
    stream: TextIO = field(default_factory=lambda: sys.stderr)
    tty: bool | None = None

    def __post_init__(self) -> None:
        self._stop = threading.Event()
        self._seen = {s: _Seen() for s in self.seed_dirs}
        self._thread: threading.Thread | None = None
        self._progress: Progress | None = None
        self._tasks: dict[int, int] = {}
        self._last_plain = -math.inf
        if self.tty is None:
            self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __enter__(self) -> SeedWatch:
        if self.tty:
            self._progress = Progress(
                TextColumn("{task.description}"), BarColumn(bar_width=24),
                TextColumn("{task.fields[line]}"),
                console=Console(file=self.stream, force_terminal=True),
                auto_refresh=False, transient=False)
            self._progress.start()
            for seed in self.seed_dirs:
                self._tasks[seed] = self._progress.add_task(
                    f"{self.label} seed {seed}", total=self.budget, line="waiting")
        self._thread = threading.Thread(target=self._run, name=f"watch {self.label}",
                                        daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self.update(final=True)
        if self._progress is not None:
            self._progress.stop()

    def _run(self) -> None:
        while not self._stop.wait(self.poll):
            self.update()

    def states(self) -> list[SeedState]:
        """Each seed now, its rate measured between the evaluations this watch has seen (else
        from the files)."""
        now, out = time.monotonic(), []
        for seed, seed_dir in sorted(self.seed_dirs.items()):
            s = read_seed(seed_dir, seed, self.budget)
            seen = self._seen[seed]
            if s.frames is not None and (seen.last is None or seen.last[1] != s.frames):
                seen.last = (now, s.frames)
                seen.first = seen.first or seen.last
            if seen.first and seen.last and seen.last[0] > seen.first[0]:
                rate = (seen.last[1] - seen.first[1]) / (seen.last[0] - seen.first[0])
                s = SeedState(s.seed, s.budget, s.frames, s.success, s.done, s.updated, rate)
            out.append(s)
        return out

    def line(self, s: SeedState) -> str:
        """``frames 12,000/20,000  success 0.420  512 frames/s  ETA 15s`` (or waiting/done)."""
        if s.frames is None:
            return "waiting"
        rate = f"{s.rate:,.0f} frames/s" if s.rate else "— frames/s"
        eta = "done" if s.done else f"ETA {duration(s.remaining / s.rate if s.rate else None)}"
        return (f"frames {s.frames:,}/{s.budget:,}  success {_success(s.success)}  {rate}  "
                f"{eta}")

    def update(self, final: bool = False) -> None:
        """Read every seed once and show it."""
        states = self.states()
        if self._progress is not None:
            for s in states:
                self._progress.update(self._tasks[s.seed], completed=s.frames or 0,
                                      line=self.line(s))
            self._progress.refresh()
            return
        now = time.monotonic()
        due = final or now - self._last_plain >= self.plain_every
        for s in states:
            seen = self._seen[s.seed]
            newly_done = s.done and not seen.reported
            moved = s.frames is not None and s.frames != seen.printed and not seen.reported
            if (due and moved) or newly_done:
                print(f"{self.label} seed {s.seed}: {self.line(s)}", file=self.stream,
                      flush=True)
                seen.reported, seen.printed = s.done, s.frames
        if due:
            self._last_plain = now
