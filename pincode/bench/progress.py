"""Progress of a benchmark while it runs: one line per timed run on stderr, with the ETA.

A bench declares its plan up front (its steps, how many runs each, an estimate of each run's
work where it has one) and reports every run::

    bench inference [4/9] fp32 library: repeat 2/3 13.1 s | 1m05s elapsed, ETA 2m10s

The ETA adds up the plan's remaining runs: a step that has run at its own mean seconds, one that
has not at its work (e.g. FLOPs) times the seconds per unit of work measured so far, else at the
mean of every run so far. Unlike :class:`pincode.core.progress.Progress` it never throttles: a bench
run is seconds to minutes, and each line is what a waiting user needs.
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import dataclass, field
from typing import TextIO

from pincode.core.progress import format_seconds


@dataclass
class Step:
    """One step of a bench's plan."""

    name: str
    """What runs, as the progress line names it (e.g. ``"fp32 library"``)."""
    runs: int
    """Runs planned (repeats, plus a warm-up where it counts)."""
    work: float | None = None
    """Work of one run in any unit shared by the plan's steps (FLOPs, rows); None: unknown."""
    seconds: list[float] = field(default_factory=list)
    """Seconds of the runs done."""


class BenchProgress:
    """Reports a bench's runs against its plan.

    Args:
        bench: the prefix of every line, e.g. ``"bench inference"``.
        stream: where lines go (default stderr).
        enabled: False prints nothing (the library default; the CLI enables it).
    """

    def __init__(self, bench: str, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.bench = bench
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.steps: dict[str, Step] = {}
        self.started = time.monotonic()
        self.lines: list[str] = []
        """Every line reported (also when disabled): what a test reads."""

    def plan(self, name: str, runs: int = 1, work: float | None = None) -> None:
        """Add step ``name`` (or change its planned runs and work)."""
        step = self.steps.setdefault(name, Step(name, runs, work))
        step.runs, step.work = runs, work if work is not None else step.work

    def skip(self, name: str, reason: str) -> None:
        """Drop ``name`` from the plan, saying why (one line)."""
        self.steps.pop(name, None)
        self._emit(f"{self.bench} {name}: skipped, {reason}")

    def done(self, name: str, seconds: float, repeat: int | None = None, of: int | None = None, note: str = "") -> None:
        """Record one run of ``name`` that took ``seconds`` and print its line."""
        step = self.steps.setdefault(name, Step(name, 1))
        step.seconds.append(seconds)
        step.runs = max(step.runs, len(step.seconds))
        position = list(self.steps).index(name) + 1
        which = f"repeat {repeat}/{of} " if repeat is not None and of is not None else ""
        eta = self.eta_s()
        tail = f"{format_seconds(time.monotonic() - self.started)} elapsed" + (
            f", ETA {format_seconds(eta)}" if eta is not None and eta > 0 else ", done" if eta == 0 else ""
        )
        extra = f" {note}" if note else ""
        self._emit(f"{self.bench} [{position}/{len(self.steps)}] {name}: {which}{seconds:.3g} s{extra} | {tail}")

    def eta_s(self) -> float | None:
        """Seconds the plan's remaining runs should take; None before any run has given a rate."""
        runs = [s for step in self.steps.values() for s in step.seconds]
        if not runs:
            return None
        rated = [
            (sum(step.seconds), step.work * len(step.seconds))
            for step in self.steps.values()
            if step.seconds and step.work
        ]
        per_work = (sum(seconds for seconds, _ in rated) / sum(work for _, work in rated)) if rated else None
        mean_run = statistics.fmean(runs)
        left = 0.0
        for step in self.steps.values():
            remaining = max(step.runs - len(step.seconds), 0)
            if not remaining:
                continue
            if step.seconds:
                each = statistics.fmean(step.seconds)
            elif step.work and per_work is not None:
                each = step.work * per_work
            else:
                each = mean_run
            left += remaining * each
        return left

    def note(self, text: str) -> None:
        """A free line (e.g. a phase that is not a timed run)."""
        self._emit(f"{self.bench}: {text}")

    def _emit(self, line: str) -> None:
        self.lines.append(line)
        if self.enabled:
            self.stream.write(line + "\n")
            self.stream.flush()
