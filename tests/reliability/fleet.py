"""Tiny pose-log deliveries for the reliability tests (DESIGN §2 formats).

``first_delivery``: 2 robots x 2 days x 2 minutes at 1 Hz (one Parquet file per day).
``second_delivery`` adds to the same folder what a monthly run meets: a late file for day 1 (its
day is re-published), a changed day-2 file with bad rows (superseded; NaN and out-of-range rows
quarantined), a new day 3 as CSV with an unparsable timestamp (undated quarantine), and a truncated
Parquet file (rejected whole). Small chunks and row groups make every phase run several times.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

DAYS = ("2026-01-05", "2026-01-06", "2026-01-07")
PROFILE = """
[ingest]
chunk_rows = 150
row_group_rows = 1000
threads = 1
publish_memory_mb = 256
quarantine_error_fraction = 0.5
file_error_fraction = 0.5
"""


def robot_frame(day: str, robots: tuple[str, ...], seconds: int = 120, seed: int = 0, start_h: int = 8) -> pd.DataFrame:
    """``robots`` driving smooth paths for ``seconds`` s at 1 Hz from ``day`` ``start_h``:00 UTC."""
    rng = np.random.default_rng(seed)
    frames = []
    t0 = pd.Timestamp(day, tz="UTC") + pd.Timedelta(hours=start_h)
    for k, rid in enumerate(robots):
        t = np.arange(seconds)
        v = 0.8 + 0.3 * np.sin(t / 30 + k)
        omega = 0.2 * np.sin(t / 20 + 2 * k)
        theta = np.cumsum(omega) + k
        frames.append(
            pd.DataFrame(
                {
                    "robot_id": rid,
                    "ts": t0 + pd.to_timedelta(t + rng.uniform(0, 0.2, seconds), unit="s"),
                    "x": 4.0 * k + np.cumsum(v * np.cos(theta)),
                    "y": np.cumsum(v * np.sin(theta)),
                    "theta": np.angle(np.exp(1j * theta)),
                    "v": v,
                    "omega": omega,
                }
            )
        )
    out = pd.concat(frames, ignore_index=True)
    out["ts"] = out["ts"].astype("datetime64[us, UTC]")
    return out


def first_delivery(folder: Path) -> Path:
    """Day 1 and day 2, two robots each."""
    folder.mkdir(parents=True, exist_ok=True)
    for k, day in enumerate(DAYS[:2]):
        robot_frame(day, ("r01", "r02"), seed=k).to_parquet(folder / f"poses_{day}.parquet", index=False)
    return folder


def second_delivery(folder: Path) -> Path:
    """Add the late, changed, new and broken files of the module docstring to ``folder``."""
    robot_frame(DAYS[0], ("r03",), seed=10).to_parquet(folder / f"poses_{DAYS[0]}_late.parquet", index=False)
    changed = robot_frame(DAYS[1], ("r01", "r02"), seed=1, seconds=140)
    changed.loc[5, "x"] = np.nan
    changed.loc[17, "v"] = 50.0
    changed.to_parquet(folder / f"poses_{DAYS[1]}.parquet", index=False)
    new = robot_frame(DAYS[2], ("r01", "r02"), seed=2)
    new["ts"] = new["ts"].dt.strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    new.loc[3, "ts"] = "not a time"
    new.to_csv(folder / f"poses_{DAYS[2]}.csv", index=False)
    whole = (folder / f"poses_{DAYS[1]}.parquet").read_bytes()
    (folder / f"poses_{DAYS[2]}_cut.parquet").write_bytes(whole[: len(whole) // 2])
    return folder


def write_profile(folder: Path) -> Path:
    """The tiny ingest profile as a TOML file."""
    path = folder / "reliability.toml"
    path.write_text(PROFILE)
    return path
