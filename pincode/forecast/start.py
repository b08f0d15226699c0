"""One forecast start for a floor whose robots were logged at different instants.

A fleet database answers "the latest pose of every robot" with records a few hundred ms apart
(docs/input-format.md: about 1 Hz per robot, each robot at its own phase, with jitter). The forecast needs
every robot at one start time ``t0``. Each robot's record at ``t_r`` is brought to ``t0`` on its
own logged odometry, ``(v, omega)`` held constant over ``dt = t0 - t_r`` (either sign), which is
exact for the unicycle::

    theta(t0) = theta + omega dt
    x(t0) = x + v / omega (sin(theta + omega dt) - sin theta)    (x + v cos(theta) dt when omega -> 0)
    y(t0) = y - v / omega (cos(theta + omega dt) - cos theta)    (y + v sin(theta) dt when omega -> 0)

A record without odometry (``v``/``omega`` are optional in docs/input-format.md) is moved on the forecast's
own reference controls at step 0 when the caller has them, else it is held where it was logged.
Over the default tolerance of 1 s at warehouse speeds (<= 1.5 m/s) a wrong rate costs at most a
metre, and the tolerance is what keeps it that small: a record farther than ``tolerance_s`` from
``t0`` is refused, naming the robot and its offset.

``t0`` is the caller's (``--at``) or, by default, the newest record's ``ts``: every robot is then
carried forward (never into the past), over at most the spread of the records.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from pincode.core.arcs import propagate
from pincode.core.channels import POSE
from pincode.core.errors import PincodeError

DEFAULT_TOLERANCE_S = 1.0
"""Largest ``|t_r - t0|`` [s] accepted by default for a robot's start record."""
MOVED_ON = ("record", "odometry", "controls", "held")
"""How each robot reached ``t0``: already there, its own odometry, the step-0 controls, held in place."""


@dataclass(frozen=True)
class StartAlignment:
    """The floor at one start time.

    Attributes:
        start: the common start ``t0`` (UTC), or None when the records carry no ``ts``.
        offsets_s: ``(R,)`` record time minus ``t0`` [s] (negative: logged before the start).
        pose: ``(R, 3)`` ``x, y, theta`` at ``t0`` [m, m, rad], headings wrapped to ``(-pi, pi]``.
        moved_on: ``(R,)`` one of :data:`MOVED_ON` per robot.
    """

    start: pd.Timestamp | None
    offsets_s: np.ndarray
    pose: np.ndarray
    moved_on: np.ndarray

    def summary(self) -> str:
        """One line for the operator, e.g. ``start 2026-01-05T08:00:00.700Z; 99 of 100 robots moved (at most 0.61 s)
        ...``."""
        if self.start is None:
            return "no ts in the start records: steps count from 0"
        shifted = self.moved_on != "record"
        text = f"start {format_ts(self.start)}"
        if not shifted.any():
            return text + "; every record at the start"
        kinds = ", ".join(
            f"{int((self.moved_on == k).sum())} on {k}" for k in MOVED_ON[1:] if (self.moved_on == k).any()
        )
        return (
            f"{text}; {int(shifted.sum())} of {len(self.moved_on)} robots brought to it "
            f"(at most {np.abs(self.offsets_s).max():.2f} s; {kinds})"
        )


def format_ts(ts: pd.Timestamp) -> str:
    """ISO-8601 UTC with a ``Z``, milliseconds only when the time has them."""
    ts = pd.Timestamp(ts).tz_convert("UTC")
    text = ts.strftime("%Y-%m-%dT%H:%M:%S")
    if ts.microsecond or ts.nanosecond:
        text += f".{ts.microsecond // 1000:03d}"
    return text + "Z"


def parse_ts(value, what: str = "--at") -> pd.Timestamp:
    """A UTC timestamp from ISO-8601 text (naive text is UTC), epoch seconds, or a Timestamp."""
    try:
        if isinstance(value, (int, float, np.integer, np.floating)) or (isinstance(value, str) and _is_number(value)):
            return pd.Timestamp(float(value), unit="s", tz="UTC")
        ts = pd.Timestamp(value)
    except (ValueError, TypeError) as exc:
        raise PincodeError(
            f"{what}: cannot read {value!r} as a time (ISO-8601 like 2026-01-05T08:00:00Z, or epoch seconds)"
        ) from exc
    if ts is pd.NaT:
        raise PincodeError(f"{what}: {value!r} is not a time")
    return ts.tz_localize("UTC") if ts.tzinfo is None else ts.tz_convert("UTC")


def to_utc(values: pd.Series, what: str = "initial poses") -> pd.Series:
    """Times of a column as UTC timestamps: ISO-8601 text (mixed precision, naive is UTC), epoch
    seconds (numbers, as docs/input-format.md allows in CSV) or timestamps."""
    try:
        if pd.api.types.is_numeric_dtype(values):
            return pd.to_datetime(values.astype(np.float64), unit="s", utc=True)
        if pd.api.types.is_datetime64_any_dtype(values):
            return pd.to_datetime(values, utc=True)
        return pd.to_datetime(values, utc=True, format="ISO8601")
    except (ValueError, TypeError) as exc:
        raise PincodeError(f"{what}: cannot read ts as times (ISO-8601 or epoch seconds): {exc}") from exc


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def common_start(ts: pd.Series | None, start=None) -> pd.Timestamp | None:
    """``start`` (parsed, UTC) if given, else the newest of ``ts``; None when neither is known."""
    if start is not None:
        return parse_ts(start, "start")
    if ts is None:
        return None
    return to_utc(ts).max()


def align_starts(
    initial: pd.DataFrame,
    tolerance_s: float = DEFAULT_TOLERANCE_S,
    start=None,
    fallback_rates: np.ndarray | None = None,
) -> StartAlignment:
    """Bring every robot of ``initial`` to one start time (module docstring).

    Args:
        initial: one row per robot: ``robot_id, x, y, theta`` and optionally ``ts`` (the record's
            time, UTC) and ``v, omega`` (its logged odometry) [m, m, rad, s, m/s, rad/s].
        tolerance_s: largest accepted ``|ts - t0|`` [s].
        start: ``t0``; default the newest ``ts``.
        fallback_rates: ``(R, 2)`` ``v, omega`` for robots whose record has no (finite) odometry,
            in the rows' order; None holds them in place.

    Returns:
        A :class:`StartAlignment` in the rows' order.

    Raises:
        PincodeError: a non-finite or negative tolerance, unreadable ``ts``, or robots farther than
            ``tolerance_s`` from ``t0`` (named with their offsets).
    """
    if not (np.isfinite(tolerance_s) and tolerance_s >= 0):
        raise PincodeError(f"start tolerance: must be a number of seconds >= 0, got {tolerance_s!r}")
    pose = np.array(initial[list(POSE)].to_numpy(np.float64))
    n = len(initial)
    has_ts = "ts" in initial.columns and initial["ts"].notna().all()
    if "ts" in initial.columns and not has_ts and initial["ts"].notna().any():
        robot = initial.loc[initial["ts"].isna(), "robot_id"].iloc[0]
        raise PincodeError(f"initial poses: robot {robot!r} has no ts (give every robot's record time, or none)")
    ts = to_utc(initial["ts"]) if has_ts else None
    t0 = common_start(ts, start)
    if t0 is None or ts is None:
        return StartAlignment(start=t0, offsets_s=np.zeros(n), pose=pose, moved_on=np.full(n, "record", dtype=object))
    offsets = (ts - t0).dt.total_seconds().to_numpy(np.float64)
    far = np.abs(offsets) > tolerance_s + 1e-9
    if far.any():
        order = np.argsort(-np.abs(offsets[far]), kind="stable")
        ids, offs = initial["robot_id"].to_numpy()[far][order], offsets[far][order]
        listed = ", ".join(f"{r!r} ({o:+.2f} s)" for r, o in zip(ids[:5], offs[:5]))
        more = f" and {far.sum() - 5} more" if far.sum() > 5 else ""
        raise PincodeError(
            f"initial poses: {int(far.sum())} robot(s) logged too far from the forecast start "
            f"{format_ts(t0)}: {listed}{more}; the start tolerance is {tolerance_s:g} s "
            "(give fresher records, a larger --start-tolerance, or resample them to the start)"
        )
    rates = np.full((n, 2), np.nan)
    if {"v", "omega"} <= set(initial.columns):
        rates = np.array(initial[["v", "omega"]].to_numpy(np.float64))  # a copy: filled in below
    logged = np.isfinite(rates).all(axis=1)
    moved_on = np.where(offsets == 0, "record", np.where(logged, "odometry", "held")).astype(object)
    if fallback_rates is not None:
        fallback = np.asarray(fallback_rates, dtype=np.float64)
        use = ~logged & np.isfinite(fallback).all(axis=1)
        rates[use] = fallback[use]
        moved_on[use & (offsets != 0)] = "controls"
    rates[~np.isfinite(rates).all(axis=1)] = 0.0
    return StartAlignment(start=t0, offsets_s=offsets, pose=propagate(pose, rates, -offsets), moved_on=moved_on)
