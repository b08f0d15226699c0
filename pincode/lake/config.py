"""``IngestConfig``: the rules and thresholds of ``pincode ingest`` (profile table ``[ingest]``)."""

from __future__ import annotations

import dataclasses
import datetime as dt
import math

from pincode.core.config import require
from pincode.core.workers import require_workers
from pincode.lake.columns import check_mapping


@dataclasses.dataclass(frozen=True)
class IngestConfig:
    """How pose logs are read, validated and published into the lake (docs/input-format.md, docs/lake.md)."""

    columns: dict[str, str] = dataclasses.field(default_factory=dict, hash=False)
    """Column mapping, canonical name -> the source's column name (``{ robot_id = "RobotName", ts =
    "Timestamp" }``); a canonical name not mapped is read under its own name. Applied to every file
    of a run; a file lacking a mapped column is rejected (``file_missing_columns``). ``pincode ingest
    --map robot_id=RobotName,ts=Timestamp`` overrides it key by key (:mod:`pincode.lake.columns`)."""
    unit_checks: bool = True
    """Per-file unit sanity checks (:mod:`pincode.lake.units`): a file whose timestamps are epoch
    milliseconds, whose positions are not metres or whose headings are degrees is rejected whole
    (``file_ts_not_seconds``, ``file_xy_not_metres``, ``file_theta_not_radians``); false: row rules only."""
    chunk_rows: int = 1_000_000
    """Rows read from a source file at a time; bounds memory for files of any size."""
    site_bounds_m: tuple[float, ...] = (-10_000.0, -10_000.0, 10_000.0, 10_000.0)
    """Site rectangle ``(x_min, y_min, x_max, y_max)`` in metres. The default, 10 km either way of the
    origin, is larger than any warehouse and catches sentinel and unit-error coordinates (``x = 1e6``);
    set the real site's rectangle for a tight check, or ``[]`` for none."""
    max_abs_v_mps: float = 3.0
    """Largest physically possible ``|v|`` in m/s; faster rows are quarantined (``v_above_limit``)."""
    max_abs_omega_radps: float = 6.0
    """Largest physically possible ``|omega|`` in rad/s; faster rows are quarantined (``omega_above_limit``)."""
    min_ts: str = "2000-01-01T00:00:00+00:00"
    """Earliest plausible timestamp (ISO-8601, UTC); older rows are quarantined (``ts_too_early``)."""
    future_slack_s: float = 300.0
    """Rows later than the ingest's start plus this many seconds are quarantined (``ts_in_future``)."""
    declared_range_slack_s: float = 60.0
    """Seconds a row may lie outside its file's declared range (the day or month in its name,
    else the run's ``--month``/``--from``/``--to``) before it is quarantined (``ts_outside_declared_range``)."""
    quarantine_warn_fraction: float = 0.01
    """Quarantined rows / rows read (over the run's new files) above which the ingest warns."""
    quarantine_error_fraction: float = 0.25
    """Quarantined rows / rows read above which the ingest fails and publishes nothing."""
    file_warn_fraction: float = 0.0
    """Files quarantined whole / new files above which the ingest warns."""
    file_error_fraction: float = 0.5
    """Files quarantined whole / new files above which the ingest fails and publishes nothing."""
    row_group_rows: int = 1_000_000
    """Rows per Parquet row group in published partitions."""
    threads: int = 2
    """DuckDB threads used while publishing a day (in each worker when ``workers`` > 1)."""
    workers: int = 1
    """Worker processes landing new files (:mod:`pincode.lake.land_pool`) and publishing dirty days
    (:mod:`pincode.lake.publish_pool`) side by side; 1: one file, then one day, after the other in the
    ingesting process, as before. The published bytes, the catalog and the summary do not depend on it.
    A landing worker holds one chunk (``chunk_rows``); a publishing worker one day (up to ~3 GB for 100
    robots at 1 Hz, sorted in memory) and ``threads`` DuckDB threads. Each starts its own Python (a
    second or two)."""
    publish_memory_mb: int = 2048
    """DuckDB memory limit while publishing a day [MiB]; a larger day's sort spills to ``LAKE/.staging``
    (if DuckDB still runs out, the day is retried once with twice the limit and one thread)."""

    memory_sort_rows: int = 16_000_000
    """Days keeping at most this many rows are sorted in memory while publishing (Arrow/numpy, about
    250 bytes a row at the peak: ~2 GB for a day of 100 robots at 1 Hz); larger days are sorted by
    DuckDB under ``publish_memory_mb``, spilling to disk (slower, bounded memory)."""

    def __post_init__(self) -> None:
        require(
            isinstance(self.columns, dict), f"columns must be a table of name = source column, got {self.columns!r}"
        )
        try:
            object.__setattr__(self, "columns", check_mapping(self.columns))
        except ValueError as exc:
            raise_config(str(exc), exc)
        require(self.chunk_rows >= 1, f"chunk_rows must be >= 1, got {self.chunk_rows}")
        require(self.row_group_rows >= 1, f"row_group_rows must be >= 1, got {self.row_group_rows}")
        require(self.threads >= 1, f"threads must be >= 1, got {self.threads}")
        require_workers(self.workers)
        require(self.memory_sort_rows >= 0, f"memory_sort_rows must be >= 0, got {self.memory_sort_rows}")
        require(self.publish_memory_mb >= 64, f"publish_memory_mb must be >= 64, got {self.publish_memory_mb}")
        require(
            len(self.site_bounds_m) in (0, 4),
            f"site_bounds_m must be empty or (x_min, y_min, x_max, y_max), got {self.site_bounds_m}",
        )
        if self.site_bounds_m:
            x0, y0, x1, y1 = self.site_bounds_m
            require(
                x0 < x1 and y0 < y1, f"site_bounds_m needs x_min < x_max and y_min < y_max, got {self.site_bounds_m}"
            )
        for name in ("max_abs_v_mps", "max_abs_omega_radps"):
            value = getattr(self, name)
            require(math.isfinite(value) and value > 0, f"{name} must be a positive number, got {value}")
        for name in ("future_slack_s", "declared_range_slack_s"):
            require(getattr(self, name) >= 0, f"{name} must be >= 0, got {getattr(self, name)}")
        try:
            parsed = dt.datetime.fromisoformat(self.min_ts)
        except ValueError as exc:
            raise_config(f"min_ts must be an ISO-8601 timestamp, got {self.min_ts!r}", exc)
        else:
            require(parsed.tzinfo is not None, f"min_ts must carry a UTC offset, got {self.min_ts!r}")
        for kind in ("quarantine", "file"):
            warn, err = getattr(self, f"{kind}_warn_fraction"), getattr(self, f"{kind}_error_fraction")
            require(0 <= warn <= 1, f"{kind}_warn_fraction must be in [0, 1], got {warn}")
            require(0 <= err <= 1, f"{kind}_error_fraction must be in [0, 1], got {err}")
            require(warn <= err, f"{kind}_warn_fraction ({warn}) must be <= {kind}_error_fraction ({err})")

    @property
    def min_timestamp(self) -> dt.datetime:
        """``min_ts`` as an aware datetime."""
        return dt.datetime.fromisoformat(self.min_ts)


def raise_config(message: str, cause: Exception) -> None:
    """Raise :class:`~pincode.core.errors.ConfigError` from ``cause``."""
    from pincode.core.errors import ConfigError

    raise ConfigError(message) from cause
