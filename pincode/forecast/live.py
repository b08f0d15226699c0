"""The inputs of a live forecast from the lake at ``at``: only what was known at ``at``.

``pincode forecast --lake LAKE --at T`` (``inputs="known"``, the default) reads

- the **causal start**: each robot's newest raw record at or before ``at`` (no older than
  ``max_age_s``), to be brought to ``at`` on its own odometry (:mod:`pincode.forecast.start`),
  never a 1 Hz spline sample (which reads records after ``at``);
- the **causal history**: at each second of the ``history_s`` before ``at``, the newest record at or
  before it advanced to it (:func:`pincode.data.causal.causal_samples`, what the datasets store);
- the **known controls**: the references of the plan waypoints issued at or before ``at``
  (:class:`pincode.data.known_plans.KnownPlans`, the lake's ``plans`` table), with each robot's
  newest odometry at step 0, and how much of the horizon a known plan covers;
- the **plan context**: each robot's known plan's last waypoint, its kind and when it is planned, as the
  ``initial`` columns ``plan_kind`` and ``plan_end_s`` (:mod:`pincode.forecast.plan_columns`) when the lake
  has plans.

So a forecast at ``at`` is the same whether the lake was read at ``at`` or a month later: the
inputs a dataset window starting at ``at`` reads with ``inputs="known"``.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pincode.core.channels import SERIES
from pincode.core.errors import PincodeError
from pincode.data.causal import causal_samples
from pincode.data.known_plans import KnownPlans
from pincode.data.plan_context import PLAN_KINDS
from pincode.data.plan_controls import PlanKinematics
from pincode.eval.plan_situation import PLAN_SITUATIONS, plan_ahead_s, plan_situations
from pincode.forecast.start import format_ts

DEFAULT_MAX_AGE_S = 5.0
"""Oldest record [s] a robot's causal start may come from (the datasets' ``max_gap_s``)."""


@dataclass(frozen=True)
class LiveInputs:
    """What was known at ``at`` for the robots of a floor.

    Attributes:
        initial: one row per robot: ``robot_id, ts, x, y, theta, v, omega`` of its newest record at or
            before ``at`` (``ts`` UTC), in robot order, and ``plan_kind, plan_end_s`` when the lake has plans.
        controls: ``robot_id, step, v, omega`` for steps ``0 .. horizon_s``: the newest odometry at
            step 0, the known plan's references after.
        history: ``robot_id, step, x, y, theta, v, omega`` of the causal samples at steps
            ``-history_s .. -1`` (seconds without a causal sample left out), or None (``history_s = 0``).
        coverage: ``(R,)`` share of the horizon a known plan covers, in robot order.
        has_plans: whether the lake holds a plans table at all.
    """

    initial: pd.DataFrame
    controls: pd.DataFrame
    history: pd.DataFrame | None
    coverage: np.ndarray
    has_plans: bool

    def situations(self, horizon_s: int) -> list[str]:
        """Each robot's plan situation over the ``horizon_s`` these inputs were read for, in robot order: a
        known plan covers it (the robot under way or standing), ends within it, or none lies ahead
        (:mod:`pincode.eval.plan_situation`, the classes the deployable evaluation reports apart)."""
        ahead = plan_ahead_s(self.coverage, horizon_s)
        speed = np.nan_to_num(self.initial["v"].to_numpy(np.float64), nan=0.0)
        return [PLAN_SITUATIONS[k] for k in plan_situations(ahead, speed, horizon_s)]

    def summary(self) -> str:
        """One line for the operator: how much of the horizon the known plans cover."""
        if not self.has_plans:
            return "plans: the lake has no plans table: every robot is assumed to stand still (coverage 0 %)"
        n = len(self.coverage)
        some = int((self.coverage > 0).sum())
        return (
            f"plans known at the start cover {100 * float(self.coverage.mean()):.0f} % of the horizon on average; "
            f"{some} of {n} robots have a known plan ahead, {n - some} are assumed to stand still after their last "
            "known waypoint"
        )


def read_live_inputs(
    con,
    lake: Path,
    at: pd.Timestamp,
    robots: list[str] | None,
    horizon_s: int,
    history_s: int = 0,
    max_age_s: float = DEFAULT_MAX_AGE_S,
    kinematics: PlanKinematics | None = None,
) -> LiveInputs:
    """The known-at-``at`` inputs of ``robots`` (None: every robot with a record at most ``max_age_s``
    before ``at``).

    ``kinematics``: how the plans are read (the model's stored reading; None: the default).

    Raises:
        PincodeError: a named robot without a record in ``[at - max_age_s, at]``, or no robot at all.
    """
    from pincode.lake.plans import has_plans, read_lake_plans

    reach_s = max(float(history_s), 0.0) + max_age_s + 1.0
    lo = at - pd.Timedelta(seconds=reach_s)
    records = _records(con, lo, at)
    newest = records[records["ts_us"] >= int((at - pd.Timedelta(seconds=max_age_s)).value // 1000)]
    newest = newest.groupby("robot_id", sort=True).tail(1).set_index("robot_id")
    if robots is None:
        wanted = sorted(newest.index)
        if not wanted:
            raise PincodeError(f"no robot has a pose record in the {max_age_s:g} s before {format_ts(at)} in {lake}")
    else:
        wanted = list(dict.fromkeys(str(r) for r in robots))
        missing = [r for r in wanted if r not in newest.index]
        if missing:
            raise PincodeError(
                f"robot(s) with no pose record in the {max_age_s:g} s before {format_ts(at)} in {lake}: "
                + ", ".join(repr(r) for r in missing[:8])
                + (f" and {len(missing) - 8} more" if len(missing) > 8 else "")
            )
    rows = newest.loc[wanted]
    initial = pd.DataFrame(
        {
            "robot_id": wanted,
            "ts": pd.to_datetime(rows["ts_us"].to_numpy(np.int64), unit="us", utc=True),
            **{c: rows[c].to_numpy(np.float64) for c in SERIES},
        }
    )
    at_s = at.value / 1e9
    day = at.tz_convert("UTC").date()
    known = KnownPlans(read_lake_plans(lake, day - dt.timedelta(days=1), day + dt.timedelta(days=1)))
    start_pose = _advanced(initial, at_s)
    speed = initial["v"].to_numpy(np.float64)[None]
    refs, coverage = known.references(
        np.array([wanted], dtype=str), np.array([at_s]), horizon_s, start_pose[None], kinematics, start_speed=speed
    )
    refs, coverage = refs[0].astype(np.float64), coverage[0].astype(np.float64)
    refs[:, 0] = np.nan_to_num(initial[["v", "omega"]].to_numpy(np.float64), nan=0.0)
    steps = np.arange(horizon_s + 1)
    controls = pd.DataFrame(
        {
            "robot_id": np.repeat(wanted, len(steps)),
            "step": np.tile(steps, len(wanted)),
            "v": refs[:, :, 0].ravel(),
            "omega": refs[:, :, 1].ravel(),
        }
    )
    history = _history(records, wanted, at_s, history_s, max_age_s) if history_s else None
    if known:
        ends = [known.plan_end(r, at_s) for r in wanted]
        initial["plan_kind"] = [None if e is None or e[0] < 0 else PLAN_KINDS[e[0]] for e in ends]
        initial["plan_end_s"] = [np.nan if e is None else e[1] for e in ends]
    return LiveInputs(initial, controls, history, coverage, has_plans(lake))


def _records(con, lo: pd.Timestamp, at: pd.Timestamp) -> pd.DataFrame:
    from pincode.core.sqlfiles import load_sql
    from pincode.lake.views import fetch_consistent

    params = {
        "lo_us": int(lo.value // 1000),
        "at_us": int(at.value // 1000),
        "d0": lo.tz_convert("UTC").date(),
        "d1": at.tz_convert("UTC").date(),
    }
    columns, rows = fetch_consistent(con, load_sql("forecast_causal_records"), params)
    frame = pd.DataFrame(rows, columns=columns)
    frame["robot_id"] = frame["robot_id"].astype(str)
    for c in SERIES:
        frame[c] = pd.to_numeric(frame[c], errors="coerce").astype(np.float64)
    return frame


def _advanced(initial: pd.DataFrame, at_s: float) -> np.ndarray:
    """``(R, 3)`` each robot's record advanced to ``at_s`` on its odometry (the plans' first-leg origin)."""
    from pincode.core.arcs import propagate

    ts_s = (initial["ts"] - pd.Timestamp(0, tz="UTC")).dt.total_seconds().to_numpy(np.float64)
    rates = np.nan_to_num(initial[["v", "omega"]].to_numpy(np.float64), nan=0.0)
    return propagate(initial[["x", "y", "theta"]].to_numpy(np.float64), rates, at_s - ts_s)


def _history(records: pd.DataFrame, robots: list[str], at_s: float, history_s: int, max_age_s: float) -> pd.DataFrame:
    """The causal samples of ``robots`` at steps ``-history_s .. -1`` as a history table."""
    steps = np.arange(-history_s, 0)
    grid = np.round(at_s) + steps if float(at_s).is_integer() else at_s + steps
    parts = []
    for robot, group in records[records["robot_id"].isin(set(robots))].groupby("robot_id", sort=False):
        ts_s = group["ts_us"].to_numpy(np.int64) / 1e6
        values = causal_samples(ts_s, group[list(SERIES)].to_numpy(np.float64), grid, max_age_s)
        ok = np.isfinite(values).all(axis=1)
        parts.append(
            pd.DataFrame({"robot_id": robot, "step": steps[ok], **{c: values[ok, i] for i, c in enumerate(SERIES)}})
        )
    if not parts:
        return pd.DataFrame(columns=["robot_id", "step", *SERIES])
    return pd.concat(parts, ignore_index=True)
