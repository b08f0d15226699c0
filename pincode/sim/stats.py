"""Realism figures of a simulated (or real) pose log: drift, mobility, record intervals.

``python -m pincode.sim.stats OUT/poses`` prints them as JSON. Corrupt rows (NaN, out-of-range)
and exact duplicates are dropped first, as ingest would.

- *unicycle drift at H s*: from a logged pose, integrate the logged ``(v, omega)`` with a
  unicycle (each record's controls held until the next record; also with the trapezoid rule) and compare with the
  logged pose
  about ``H`` s later; mean metres over start records every 10 s (windows with a gap > 3 s are
  skipped), for all windows and for windows in which the robot travels more than 1 m (by odometry).
- *mobile fraction per minute*: share of the fleet with any record of ``|v| > 0.05`` m/s or
  ``|omega| > 0.05`` rad/s in that minute (and, stricter, with a mean speed over 0.1 m/s).
- *record intervals*: percentiles of the time between consecutive records of a robot, the share of
  timestamps that are not whole seconds, and the spread of per-robot phases.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from pincode.core.channels import SERIES

PERCENTILES = (1, 5, 25, 50, 75, 95, 99)


def load_poses(path: str | Path) -> dict[str, np.ndarray]:
    """Clean records of a file or folder: ``robot`` codes, ``t`` [s since epoch], ``x, y, theta, v, omega``."""
    path = Path(path)
    files = sorted(path.glob("poses_*")) if path.is_dir() else [path]
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("robot_id", "t", "x", "y", "theta", "v", "omega")}
    for f in files:
        if f.suffix == ".csv":
            table = pacsv.read_csv(f)
            ts = (
                pc.strptime(table.column("ts"), format="%Y-%m-%dT%H:%M:%S%.fZ", unit="us")
                if table.column("ts").type == "string"
                else table.column("ts")
            )
        else:
            table = pq.read_table(f)
            ts = table.column("ts")
        cols["t"].append(ts.cast(pa.timestamp("us", tz="UTC")).cast(pa.int64()).to_numpy() / 1e6)
        cols["robot_id"].append(np.asarray(table.column("robot_id").to_numpy(zero_copy_only=False)))
        for c in SERIES:
            cols[c].append(table.column(c).to_numpy(zero_copy_only=False).astype(np.float64))
    out = {k: np.concatenate(v) for k, v in cols.items()}
    names, robot = np.unique(out.pop("robot_id"), return_inverse=True)
    out["robot"] = robot
    ok = np.ones(len(robot), dtype=bool)
    for c in SERIES:
        ok &= np.isfinite(out[c])
    ok &= (np.abs(out["x"]) < 1e4) & (np.abs(out["y"]) < 1e4) & (np.abs(out["v"]) < 5) & (np.abs(out["omega"]) < 10)
    out = {k: v[ok] for k, v in out.items()}
    order = np.lexsort((out["t"], out["robot"]))
    out = {k: v[order] for k, v in out.items()}
    keep = np.ones(len(out["t"]), dtype=bool)
    keep[1:] = (np.diff(out["t"]) != 0) | (np.diff(out["robot"]) != 0)
    return {k: v[keep] for k, v in out.items()}


def unicycle_drift(
    rec: dict[str, np.ndarray], horizons_s=(10, 60), every: int = 10, scheme: str = "hold"
) -> dict[str, dict[str, float]]:
    """Mean drift [m] of unicycle-integrated logged controls at each horizon (see module doc).

    ``scheme``: ``hold`` (each record's controls held until the next record, forward Euler) or
    ``trapezoid`` (the mean of two consecutive records' controls over the interval between them).
    """
    result: dict[str, dict[str, float]] = {}
    robots = np.unique(rec["robot"])
    for h in horizons_s:
        errs, moving = [], []
        k = int(h * 1.2) + 2
        for r in robots:
            sel = rec["robot"] == r
            t, x, y, th, v, w = (rec[c][sel] for c in ("t", "x", "y", "theta", "v", "omega"))
            if len(t) < k + 1:
                continue
            starts = np.arange(0, len(t) - k, every)
            idx = starts[:, None] + np.arange(k + 1)[None, :]
            dt = np.diff(t[idx], axis=1)  # (S, k)
            if scheme == "hold":
                vs, ws = v[idx[:, :-1]], w[idx[:, :-1]]
            else:
                vs, ws = 0.5 * (v[idx[:, :-1]] + v[idx[:, 1:]]), 0.5 * (w[idx[:, :-1]] + w[idx[:, 1:]])
            turned = np.cumsum(ws * dt, axis=1)
            heading = th[starts][:, None] + np.concatenate([np.zeros((len(starts), 1)), turned], axis=1)[:, :-1]
            if scheme != "hold":
                heading = heading + 0.5 * ws * dt  # mid-interval heading
            px = x[starts][:, None] + np.cumsum(vs * np.cos(heading) * dt, axis=1)
            py = y[starts][:, None] + np.cumsum(vs * np.sin(heading) * dt, axis=1)
            elapsed = t[idx[:, 1:]] - t[starts][:, None]
            j = np.argmin(np.abs(elapsed - h), axis=1)  # record closest to t0 + h
            rows = np.arange(len(starts))
            ok = (np.abs(elapsed[rows, j] - h) < 1.0) & (dt.max(axis=1) <= 3.0)
            err = np.hypot(px[rows, j] - x[idx[rows, j + 1]], py[rows, j] - y[idx[rows, j + 1]])
            travelled = np.cumsum(np.abs(v[idx[:, :-1]]) * dt, axis=1)[rows, j]
            errs.append(err[ok])
            moving.append(err[ok & (travelled > 1.0)])
        e, m = np.concatenate(errs), np.concatenate(moving)
        result[f"{h}s"] = {
            "mean_m": float(e.mean()),
            "mean_m_moving": float(m.mean()) if len(m) else float("nan"),
            "p95_m_moving": float(np.percentile(m, 95)) if len(m) else float("nan"),
            "windows": int(len(e)),
            "moving_windows": int(len(m)),
        }
    return result


def mobile_fraction(rec: dict[str, np.ndarray], v_min: float = 0.05, omega_min: float = 0.05) -> dict[str, float]:
    """Share of the fleet that moves in each minute: mean and percentiles over the minutes."""
    n_robots = len(np.unique(rec["robot"]))
    minute = np.floor(rec["t"] / 60.0).astype(np.int64)
    mv = (np.abs(rec["v"]) > v_min) | (np.abs(rec["omega"]) > omega_min)
    lo = minute.min()
    key = (minute - lo) * n_robots + rec["robot"]
    moving = np.zeros((minute.max() - lo + 1) * n_robots, dtype=bool)
    moving[key[mv]] = True
    frac = moving.reshape(-1, n_robots).mean(axis=1)
    # stricter: the robot's mean odometry speed over the minute exceeds 0.1 m/s
    speed_sum = np.bincount(key, weights=np.abs(rec["v"]), minlength=moving.size)
    count = np.bincount(key, minlength=moving.size)
    fast = (speed_sum / np.maximum(count, 1)).reshape(-1, n_robots) > 0.1
    return {
        "mean": float(frac.mean()),
        "mean_speed_over_0.1_mean": float(fast.mean(axis=1).mean()),
        "mean_speed_over_0.1_busiest_hour": float(max(fast[i : i + 60].mean() for i in range(0, len(frac), 60))),
        "p50": float(np.median(frac)),
        "p95": float(np.percentile(frac, 95)),
        "max": float(frac.max()),
        "minutes": int(len(frac)),
        "busiest_hour_mean": float(max(frac[i : i + 60].mean() for i in range(0, len(frac), 60))),
    }


def record_intervals(rec: dict[str, np.ndarray]) -> dict[str, object]:
    """Percentiles of the time between consecutive records of each robot [s], and phase spread."""
    same = np.diff(rec["robot"]) == 0
    gaps = np.diff(rec["t"])[same]
    frac = rec["t"] - np.floor(rec["t"])
    phases = [float(np.median(frac[rec["robot"] == r])) for r in np.unique(rec["robot"])]
    return {
        "percentiles_s": {str(p): float(np.percentile(gaps, p)) for p in PERCENTILES},
        "share_over_2s": float((gaps > 2.0).mean()),
        "share_not_whole_second": float((frac > 1e-6).mean()),
        "robot_phase_spread_s": float(np.ptp(phases)),
        "records": int(len(rec["t"])),
    }


def summarise(path: str | Path) -> dict[str, object]:
    """All three figures for a pose file or folder."""
    rec = load_poses(path)
    return {
        "unicycle_drift": unicycle_drift(rec),
        "unicycle_drift_trapezoid": unicycle_drift(rec, scheme="trapezoid"),
        "mobile_fraction_per_minute": mobile_fraction(rec),
        "record_intervals": record_intervals(rec),
    }


if __name__ == "__main__":
    print(json.dumps(summarise(sys.argv[1]), indent=2))
