"""``DatasetConfig``: how poses become a training dataset (the ``[dataset]`` table of a profile).

Resampling (1 Hz cubic splines, gap rule), windowing (length, slide, top-N) and the day-based
split are all configured here, so one frozen value names a dataset: its id hashes this config
together with the lake snapshot (all but ``workers``, which says how the work runs, not what it
makes).
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass

from pincode.core.config import require
from pincode.core.workers import require_workers


def parse_day(value: str | None, field: str) -> dt.date | None:
    """``'YYYY-MM-DD'`` -> date (None stays None); a clear error naming ``field`` otherwise."""
    if value is None:
        return None
    try:
        return dt.date.fromisoformat(str(value))
    except ValueError:
        require(False, f"{field} must be a day 'YYYY-MM-DD', got {value!r}")
    return None  # unreachable


@dataclass(frozen=True)
class DatasetConfig:
    """Resampling, windowing and split settings of one dataset build."""

    max_gap_s: float = 5.0
    """Longest gap between two raw records [s] that a spline may bridge; a longer gap ends a segment."""

    max_speed_mps: float = 5.0
    """Fastest plausible motion between two records [m/s]. A record implying more with both of its
    neighbours (while they agree with each other) is an outlier: dropped and counted. A faster step
    that persists (a teleport) ends the segment like a gap."""

    min_dt_s: float = 0.05
    """Records closer than this to the previous record [s] are near-duplicates: dropped and counted
    (two knots a millisecond apart would turn position noise into huge spline slopes)."""

    window_s: int = 240
    """Window length W [s]; a window holds W + 1 samples at 1 Hz (t = 0 .. W)."""

    slide_s: int = 10
    """Seconds between window starts; starts are whole multiples of this in UTC."""

    top_n: int = 10
    """Robots per window: the N that travel farthest among those with a complete segment (10; 100 for scaling)."""

    train_fraction: float = 0.8
    """Share of (non-test) days used for training; the earliest days train, the later ones validate."""

    test_fraction: float = 0.0
    """Share of the days held out as ``test`` (the last ``max(1, floor(test_fraction * n))`` days; 0: none).
    Test days serve only the reported and gated figures, never a choice (DESIGN §4). Exclusive with
    ``test_start``/``test_end``."""

    start: str | None = None
    """First day ``YYYY-MM-DD`` of the lake to use (inclusive); None: the lake's first day."""

    end: str | None = None
    """Last day ``YYYY-MM-DD`` of the lake to use (inclusive); None: the lake's last day."""

    test_start: str | None = None
    """First day of an optional held-out test range (inclusive); None: no test split."""

    test_end: str | None = None
    """Last day of the held-out test range (inclusive); required with ``test_start``."""

    edge_pad_s: int = 120
    """Seconds of the neighbouring days read at each midnight, so that splines cross it unbroken."""

    history_s: int = 0
    """Seconds of each robot's recent past stored before every window's start (the input of the
    model's history encoder, ``[model] history_s``); 0: none, the paper's setting. History seconds
    the robot's segment does not have are stored as NaN and masked."""

    workers: int = 1
    """Worker processes resampling robot chunks (``pincode.data.resample_pool``); 1: all in this
    process, as before. The partitions are byte-identical for any value, so it is left out of the
    dataset id. Each worker holds one 16-robot chunk of a day (~90 MB at 1 Hz) and starts its own
    Python (a second or two); this process still writes every partition."""

    def __post_init__(self) -> None:
        require(1.0 <= self.max_gap_s <= 3600.0, f"max_gap_s must be in [1, 3600] s, got {self.max_gap_s}")
        require(
            0.1 <= self.max_speed_mps <= 100.0, f"max_speed_mps must be in [0.1, 100] m/s, got {self.max_speed_mps}"
        )
        require(0.0 <= self.min_dt_s < 1.0, f"min_dt_s must be in [0, 1) s, got {self.min_dt_s}")
        require(
            isinstance(self.window_s, int) and 2 <= self.window_s <= 3600,
            f"window_s must be an integer in [2, 3600] s, got {self.window_s!r}",
        )
        require(
            isinstance(self.slide_s, int) and 1 <= self.slide_s <= 86400 and 86400 % self.slide_s == 0,
            f"slide_s must be a whole number of seconds dividing a day (1, 2, 5, 10, 60, ...), got {self.slide_s!r}",
        )
        require(
            isinstance(self.top_n, int) and 1 <= self.top_n <= 10000,
            f"top_n must be an integer in [1, 10000], got {self.top_n!r}",
        )
        require(0.0 < self.train_fraction <= 1.0, f"train_fraction must be in (0, 1], got {self.train_fraction}")
        require(0.0 <= self.test_fraction < 1.0, f"test_fraction must be in [0, 1), got {self.test_fraction}")
        require(
            not (self.test_fraction > 0 and self.test_start is not None),
            "give either test_fraction or test_start/test_end for the test split, not both",
        )
        require(
            isinstance(self.edge_pad_s, int) and 10 <= self.edge_pad_s <= 3600,
            f"edge_pad_s must be an integer in [10, 3600] s, got {self.edge_pad_s!r}",
        )
        require(
            isinstance(self.history_s, int) and 0 <= self.history_s <= 3600,
            f"history_s must be an integer in [0, 3600] s, got {self.history_s!r}",
        )
        require_workers(self.workers)
        start, end = parse_day(self.start, "start"), parse_day(self.end, "end")
        require(start is None or end is None or start <= end, f"start {self.start} is after end {self.end}")
        t0, t1 = parse_day(self.test_start, "test_start"), parse_day(self.test_end, "test_end")
        require((t0 is None) == (t1 is None), "test_start and test_end must be given together")
        require(t0 is None or t1 is None or t0 <= t1, f"test_start {self.test_start} is after test_end {self.test_end}")

    @property
    def day_range(self) -> tuple[dt.date | None, dt.date | None]:
        """``(start, end)`` as dates (either may be None: open)."""
        return parse_day(self.start, "start"), parse_day(self.end, "end")

    @property
    def test_range(self) -> tuple[dt.date, dt.date] | None:
        """The held-out test days ``(first, last)``, or None."""
        t0, t1 = parse_day(self.test_start, "test_start"), parse_day(self.test_end, "test_end")
        return None if t0 is None or t1 is None else (t0, t1)
