"""Progress reporting for long work: one line with count, rate and ETA.

Library functions take an optional ``progress`` callback rather than printing; the CLI passes a
:class:`Progress`, tests pass nothing. Where the line goes:

- a TTY: one line rewritten in place (at most every 0.2 s);
- otherwise, when a handler is attached to the ``pincode`` loggers (a Prefect run with
  ``PREFECT_LOGGING_EXTRA_LOGGERS=pincode``, or an application's own logging): an INFO record of
  logger ``pincode.core.progress``, at most every ``max(interval_s, 10 s)`` or at each new tenth of
  ``total``, and the final line from :meth:`Progress.close`; so a flow run's logs, and the Prefect
  UI, show each stage's progress and ETA;
- otherwise (a CLI run into a pipe or a file): a line on the stream at most every ``interval_s``
  seconds, so CI logs are not flooded.
"""

from __future__ import annotations

import logging
import sys
import time
from typing import TextIO

log = logging.getLogger("pincode.core.progress")

LOG_INTERVAL_S = 10.0
"""Least seconds between two progress records on the logging path (tenths of ``total`` aside)."""


class Progress:
    """Counts units of work toward ``total`` and reports rate and ETA.

    Args:
        label: what is being counted, e.g. ``"simulate days"``.
        total: expected units, or None when unknown.
        unit: the unit name shown after the count.
        interval_s: minimum seconds between two reports on a non-TTY stream.
        stream: where to write (default stderr).
        enabled: False reports nothing.
        logger: the logger of the logging path (default ``pincode.core.progress``).
    """

    def __init__(
        self,
        label: str,
        total: int | None = None,
        unit: str = "",
        interval_s: float = 5.0,
        stream: TextIO | None = None,
        enabled: bool = True,
        logger: logging.Logger | None = None,
    ) -> None:
        self.label, self.total, self.unit, self.interval_s = label, total, unit, interval_s
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.logger = logger or log
        self.done = 0
        self.started = time.monotonic()
        self._last_report = float("-inf")  # the first update reports
        self._logged_tenth = 0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, n: int = 1, note: str = "") -> None:
        """Add ``n`` finished units; ``note`` is appended to the line (e.g. current day, loss)."""
        self.done += n
        if not self.enabled:
            return
        now = time.monotonic()
        final = self.total is not None and self.done >= self.total
        if not self._tty and self._logging():
            tenth = self._tenth()
            # the final line is close()'s, so a finished stage logs its summary once
            if final or (
                now - self._last_report < max(self.interval_s, LOG_INTERVAL_S) and tenth <= self._logged_tenth
            ):
                return
            self._last_report, self._logged_tenth = now, tenth
            self.logger.info(self.line(note))
            return
        if not final and now - self._last_report < (0.2 if self._tty else self.interval_s):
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
        """Finish the line on a TTY and print (or log) a final summary."""
        if not self.enabled:
            return
        if not self._tty and self._logging():
            self.logger.info(self.line(note))
            return
        self.stream.write(("\r" if self._tty else "") + self.line(note) + "\n")
        self.stream.flush()

    def _logging(self) -> bool:
        """Whether reports go to ``self.logger``: it takes INFO and a handler sits on it or on a
        parent below the root (the root's own handlers, e.g. pytest's, do not count)."""
        if not self.logger.isEnabledFor(logging.INFO):
            return False
        node: logging.Logger | None = self.logger
        while node is not None and node is not logging.getLogger():
            if node.handlers:
                return True
            node = node.parent if node.propagate else None
        return False

    def _tenth(self) -> int:
        """How many tenths of ``total`` are done (0 without a total)."""
        return 10 * self.done // self.total if self.total else 0


def format_seconds(seconds: float) -> str:
    """``75.2`` -> ``'1m15s'``; ``3.2`` -> ``'3.2s'``."""
    if seconds < 60:
        return f"{seconds:.1f}s"
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"
