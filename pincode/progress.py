"""Progress reporting for long work: a line on stderr with count, rate and ETA.

Library functions take an optional ``progress`` callback rather than printing; the CLI passes a
:class:`Progress`, tests pass nothing. It rewrites one line on a TTY and prints at most one line
every ``interval_s`` seconds otherwise (so CI and Prefect logs are not flooded).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Counts units of work toward ``total`` and reports rate and ETA.

    Args:
        label: what is being counted, e.g. ``"simulate days"``.
        total: expected units, or None when unknown.
        unit: the unit name shown after the count.
        interval_s: minimum seconds between two reports on a non-TTY stream.
        stream: where to write (default stderr).
    """

    def __init__(self, label: str, total: int | None = None, unit: str = "", interval_s: float = 5.0,
                 stream: TextIO | None = None, enabled: bool = True) -> None:
        self.label, self.total, self.unit, self.interval_s = label, total, unit, interval_s
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.done = 0
        self.started = time.monotonic()
        self._last_report = 0.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, n: int = 1, note: str = "") -> None:
        """Add ``n`` finished units; ``note`` is appended to the line (e.g. current day, loss)."""
        self.done += n
        now = time.monotonic()
        final = self.total is not None and self.done >= self.total
        if not self.enabled or (not final and now - self._last_report < (0.2 if self._tty else self.interval_s)):
            return
        self._last_report = now
        self.stream.write(("\r" if self._tty else "") + self.line(note) + ("" if self._tty and not final else "\n"))
        self.stream.flush()

    def line(self, note: str = "") -> str:
        """The current report as one line."""
        elapsed = max(time.monotonic() - self.started, 1e-9)
        rate = self.done / elapsed
        count = f"{self.done}/{self.total}" if self.total is not None else f"{self.done}"
        eta = ""
        if self.total is not None and rate > 0 and self.done < self.total:
            eta = f" ETA {format_seconds((self.total - self.done) / rate)}"
        extra = f" {note}" if note else ""
        return f"{self.label}: {count} {self.unit} ({rate:.3g}/s, {format_seconds(elapsed)}){eta}{extra}"

    def close(self, note: str = "") -> None:
        """Finish the line on a TTY and print a final summary."""
        if self.enabled:
            self.stream.write(("\r" if self._tty else "") + self.line(note) + "\n")
            self.stream.flush()


def format_seconds(seconds: float) -> str:
    """``75.2`` -> ``'1m15s'``; ``3.2`` -> ``'3.2s'``."""
    if seconds < 60:
        return f"{seconds:.1f}s"
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"
