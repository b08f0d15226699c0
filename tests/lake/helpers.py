"""Tiny pose logs in the DESIGN §2 formats, and a byte fingerprint of a lake (test helpers)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd


def poses_frame(
    day: str = "2025-01-03",
    robots: tuple[str, ...] = ("r1", "r2"),
    seconds: int = 20,
    start_s: int = 0,
    controls: bool = True,
) -> pd.DataFrame:
    """``robots`` x ``seconds`` records at 1 Hz from ``day`` 00:00:00 + ``start_s``; robot k moves at k m/s along x."""
    rows = []
    t0 = pd.Timestamp(day, tz="UTC") + pd.Timedelta(seconds=start_s)
    for k, rid in enumerate(robots):
        t = np.arange(seconds)
        frame = pd.DataFrame(
            {
                "robot_id": rid,
                "ts": t0 + pd.to_timedelta(t, unit="s"),
                "x": k * t.astype(float),
                "y": float(k),
                "theta": 0.1 * k,
            }
        )
        if controls:
            frame["v"] = float(k)
            frame["omega"] = 0.0
        rows.append(frame)
    out = pd.concat(rows, ignore_index=True)
    out["ts"] = out["ts"].astype("datetime64[us, UTC]")
    return out


def write(frame: pd.DataFrame, path: Path) -> Path:
    """Write ``frame`` as Parquet, CSV or CSV.gz by ``path``'s suffix (CSV ts as ISO-8601)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.name.endswith(".parquet"):
        frame.to_parquet(path, index=False)
    else:
        frame.to_csv(path, index=False, compression="gzip" if path.name.endswith(".gz") else None)
    return path


def lake_bytes(lake: Path) -> dict[str, str]:
    """Relative path -> SHA-256 of every published Parquet file (poses and quarantine)."""
    out = {}
    for folder in ("poses", "quarantine"):
        for path in sorted((lake / folder).rglob("*.parquet")):
            out[str(path.relative_to(lake))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out
