"""The ``history`` table of a forecast request: each robot's recent past, for a model that reads it.

A model with a history encoder (``[model] history_s > 0``, :mod:`pincode.model.history`) needs each
robot's logged poses and odometry over the ``history_s`` seconds before the start. The table has
one row per robot and second, the pose-log column names (docs/input-format.md):

``robot_id, x, y, theta, v, omega`` [m, m, rad, m/s, rad/s] and either ``step`` (whole seconds
relative to the start, ``-history_s .. -1``) or ``ts`` (UTC, on whole seconds before the start).

Seconds a robot did not log are simply absent (they become NaN, which the encoder masks); a robot
absent from the table, or every robot of a request without the table, gets an empty history (a
robot that just started logging). Rows older than ``history_s`` are ignored. Rows at or after the
start are refused: they would be the future.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pincode.core.channels import SERIES
from pincode.core.errors import PincodeError

HISTORY_VALUES = SERIES
"""The value columns of a history row, in the order the model reads them."""


def require_history(history, history_s: int, source: str = "") -> None:
    """Log that a model which reads ``history_s`` s of each robot's past got none (``history`` None).

    Not an error: such a request is forecast as for robots that just started logging (an all-missing
    history, which the encoder masks; docs/results.md reports what that costs). Kept as the one place
    that says so.
    """
    if history_s and history is None:
        import logging

        logging.getLogger("pincode.forecast").info(
            "%s reads each robot's last %d s before the start and got no history table: every robot is "
            "forecast as one without a past (give --history FILE, or --lake LAKE --at T, for better forecasts)",
            source or "this model",
            history_s,
        )


def history_steps(table: pd.DataFrame, start: pd.Timestamp | None) -> np.ndarray:
    """``(rows,)`` int64 seconds relative to the start of every row (``step``, or ``ts - start``).

    Raises:
        PincodeError: no ``step``/``ts`` column, ``ts`` without a known start, steps off whole seconds.
    """
    if "step" in table.columns and table["step"].notna().all():
        step = pd.to_numeric(table["step"], errors="coerce").to_numpy(np.float64)
    elif "ts" in table.columns:
        if start is None:
            raise PincodeError("history: rows with ts need a known start (give the initial rows' ts or start=)")
        ts = pd.to_datetime(table["ts"], utc=True, errors="coerce")
        if ts.isna().any():
            raise PincodeError(f"history row {int(np.flatnonzero(ts.isna().to_numpy())[0])}: ts is not a time")
        step = (ts - start).dt.total_seconds().to_numpy(np.float64)
    else:
        raise PincodeError("history: needs a step column (seconds before the start, negative) or a ts column")
    bad = ~np.isfinite(step) | ~np.isclose(step, np.round(step), atol=1e-3)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise PincodeError(f"history row {row}: step {step[row]!r} is not a whole second relative to the start")
    return np.round(step).astype(np.int64)


def history_array(
    table: pd.DataFrame | None, robot_ids: np.ndarray, history_s: int, start: pd.Timestamp | None = None
) -> np.ndarray:
    """``(R, history_s, 5)`` float32 of each robot of ``robot_ids`` at steps ``-history_s .. -1`` (NaN: not given).

    Raises:
        PincodeError: a missing column, a row at or after the start, a robot not in the request, a
            repeated (robot, step), a non-finite value; each names the row.
    """
    out = np.full((len(robot_ids), history_s, len(HISTORY_VALUES)), np.nan, dtype=np.float32)
    if table is None or len(table) == 0 or history_s == 0:
        return out
    missing = [c for c in ("robot_id", *HISTORY_VALUES) if c not in table.columns]
    if missing:
        raise PincodeError(
            f"history: missing column(s) {', '.join(missing)} (robot_id, step or ts, x, y, theta, v, omega)"
        )
    table = table.reset_index(drop=True)
    step = history_steps(table, start)
    future = step >= 0
    if future.any():
        row = int(np.flatnonzero(future)[0])
        raise PincodeError(
            f"history row {row}: step {int(step[row])} is not before the start (history rows must be "
            "the robot's past, steps -history_s .. -1)"
        )
    robots = table["robot_id"].astype(str).to_numpy()
    slot = {str(r): i for i, r in enumerate(robot_ids)}
    unknown = sorted(set(robots) - set(slot))
    if unknown:
        raise PincodeError(f"history: robot(s) {', '.join(unknown[:5])} are not in the request's initial rows")
    values = table[list(HISTORY_VALUES)].apply(pd.to_numeric, errors="coerce").to_numpy(np.float64)
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise PincodeError(
            f"history row {row} (robot {robots[row]!r}, step {int(step[row])}): x, y, theta, v, omega "
            "must be finite numbers (leave a second out instead)"
        )
    keep = step >= -history_s
    index = np.array([slot[r] for r in robots], dtype=np.int64)
    seen = pd.Series(index[keep] * (history_s + 1) + (step[keep] + history_s))
    if seen.duplicated().any():
        row = int(np.flatnonzero(keep)[int(np.flatnonzero(seen.duplicated().to_numpy())[0])])
        raise PincodeError(f"history row {row}: robot {robots[row]!r} has step {int(step[row])} twice")
    out[index[keep], step[keep] + history_s] = values[keep].astype(np.float32)
    return out
