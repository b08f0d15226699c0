"""Forecast a floor straight from the lake at a time ``at`` (``pincode forecast --lake LAKE --at T``).

Two kinds of inputs. ``inputs="known"`` (the command's default) is a live forecast: only what was
known at ``at`` (:mod:`pincode.forecast.live`): each robot's newest record at or before ``at``
brought to it on its odometry, its causal history, and the references of the plans issued by
``at`` (with how much of the horizon they cover); scored against what the lake logged when it
holds the horizon. ``inputs="logged"`` (``--inputs logged``) is the paper's protocol, described
below: the 1 Hz start and the controls the lake logged after ``at``, known only in hindsight.

1. *The floor at* ``at``: on a whole second, each robot's pose is read from ``poses_1hz`` (the
   resampled grid, the state the models were trained on); a robot without a 1 Hz row there (a
   segment edge, a day not resampled yet), or any robot when ``at`` is not on a whole second, gets
   its nearest raw record of ``poses``, brought to ``at`` on its logged odometry
   (:mod:`pincode.forecast.start`). A robot is present when it has a record within the start
   tolerance of ``at``; by default the floor is every present robot, ``robots`` names it instead.
2. *The controls*: a given table (``controls`` or ``waypoints``), or else the controls the lake
   logged over ``[at, at + horizon_s]`` (``poses_1hz``'s ``v, omega``, one segment, no gap).
   For a model that reads each robot's past (``[model] history_s``), its ``poses_1hz`` rows over
   ``[at - history_s, at - 1]`` of the segment it is in at ``at`` are the request's ``history`` table,
   as a dataset stores them before each window (a robot that just started logging has less).
3. *The back-test*: the forecast scored against the poses logged over the same seconds (ADE/FDE per
   horizon, :mod:`pincode.eval.metrics`), beside the unicycle on the same initial poses and controls.
   Always when the controls are the logged ones; with given controls when asked, or automatically
   when the lake holds the whole horizon for every robot of the floor.

A robot whose logged series does not cover the horizon cannot be forecast on logged controls nor
scored: an error that names it when the floor was named (``robots`` or a controls table), else it
is left out of the floor with a note (an automatic floor is the robots the lake can answer for).

Times are UTC; the lake's time range is read from its first and last day partitions only, and the
records around ``at`` from the days that ``at`` (and ``at + horizon_s``) touch, so the cost of a
forecast does not grow with the lake's length.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import torch

from pincode.core.channels import SERIES
from pincode.core.errors import DataError, PincodeError
from pincode.data.plan_controls import PlanKinematics
from pincode.forecast.live import DEFAULT_MAX_AGE_S
from pincode.forecast.service import REST_TO_REST, FloorRequest, Forecaster, forecast_table, prepare_request
from pincode.forecast.start import DEFAULT_TOLERANCE_S, format_ts, parse_ts

HORIZONS_S = (5, 10, 60, 120, 180, 240)
"""Horizons scored by a back-test (those up to its horizon, and the horizon itself) [s]."""
SEARCH_S = 3600
"""How far from ``at`` a robot's nearest record is looked for, to say where it was [s]."""


@dataclass(frozen=True)
class LakeFloor:
    """The robots of the lake at ``at``.

    Attributes:
        at: the forecast start (UTC).
        initial: one row per robot of the floor: ``robot_id, ts, x, y, theta, v, omega, source``
            (``source``: ``poses_1hz`` or ``poses``; ``ts`` the record's time).
        lake_range: first and last raw record of the lake (UTC).
        absent: robots logged on the day(s) of ``at`` without a record within the tolerance of it
            (an automatic floor leaves them out).
        series: the ``poses_1hz`` rows of the floor's robots from ``at`` to ``at + follow_s``
            (``robot_id, step, x, y, theta, v, omega, segment_id``; empty off the second grid).
    """

    at: pd.Timestamp
    initial: pd.DataFrame
    lake_range: tuple[pd.Timestamp, pd.Timestamp]
    absent: tuple[str, ...] = ()
    series: pd.DataFrame = field(default_factory=pd.DataFrame)


@dataclass(frozen=True)
class Logged:
    """The 1 Hz series the lake logged from ``at`` on, for the robots of a floor.

    Attributes:
        robot_ids: ``(R,)`` str.
        covered_s: ``(R,)`` int seconds after ``at`` up to which the series is whole (one segment,
            every second); ``-1``: no 1 Hz sample at ``at`` itself.
        poses: ``(R, horizon_s + 1, 3)`` logged ``x, y, theta`` (NaN beyond ``covered_s``).
        controls: ``(R, horizon_s + 1, 2)`` logged ``v, omega`` (NaN beyond ``covered_s``).
    """

    robot_ids: np.ndarray
    covered_s: np.ndarray
    poses: np.ndarray
    controls: np.ndarray

    @property
    def horizon_s(self) -> int:
        return int(self.poses.shape[1] - 1)

    def uncovered(self) -> np.ndarray:
        """Bool ``(R,)``: robots whose series stops before the horizon."""
        return self.covered_s < self.horizon_s

    def controls_table(self, keep: np.ndarray | None = None) -> pd.DataFrame:
        """``robot_id, step, v, omega`` of the robots in ``keep`` (default all), steps ``0 .. horizon_s``."""
        idx = np.arange(len(self.robot_ids)) if keep is None else np.flatnonzero(keep)
        steps = np.arange(self.horizon_s + 1)
        return pd.DataFrame(
            {
                "robot_id": np.repeat(self.robot_ids[idx], len(steps)),
                "step": np.tile(steps, len(idx)),
                "v": self.controls[idx, :, 0].ravel(),
                "omega": self.controls[idx, :, 1].ravel(),
            }
        )


@dataclass(frozen=True)
class Backtest:
    """A forecast scored against what the lake logged.

    Attributes:
        horizons_s: the scored horizons [s].
        robots: robots scored.
        moving: horizon -> robots whose logged position got farther than 0.5 m from the start.
        models: ``{"pincode": {h: (ade_m, fde_m)}, "unicycle": {...}}`` [m].
    """

    horizons_s: tuple[int, ...]
    robots: int
    moving: dict[int, int]
    models: dict[str, dict[int, tuple[float, float]]]

    def lines(self) -> list[str]:
        """A small table: one row per horizon, ADE and FDE of each model."""
        names = list(self.models)
        head = f"{'horizon':>8} {'moving':>7} " + " ".join(f"{n + ' ADE':>14} {n + ' FDE':>14}" for n in names)
        rows = [head]
        for h in self.horizons_s:
            cells = " ".join(f"{self.models[n][h][0]:>12.3f} m {self.models[n][h][1]:>12.3f} m" for n in names)
            rows.append(f"{h:>6} s {self.moving[h]:>7} {cells}")
        return rows

    def to_json(self) -> dict:
        """The evaluation JSON's shape (docs/evaluation.md): ``{"horizons_s", "robots", "models": {NAME: {"ade_m",
        "fde_m"}}}``."""
        return {
            "horizons_s": list(self.horizons_s),
            "robots": self.robots,
            "moving": {str(h): n for h, n in self.moving.items()},
            "models": {
                name: {"ade_m": {str(h): v[0] for h, v in per.items()}, "fde_m": {str(h): v[1] for h, v in per.items()}}
                for name, per in self.models.items()
            },
        }


@dataclass(frozen=True)
class LakeForecast:
    """What :func:`forecast_from_lake` answers.

    Attributes:
        floor: the robots read at ``at`` (before any was left out for its logged controls).
        request: the checked request that was forecast (its robots: the floor's, less those left out).
        forecast: the answer table ``robot_id, step, ts, x, y, theta``.
        model_seconds: wall time of the model call [s].
        controls_from: ``"known"`` (the plans known at ``at``), ``"logged"`` or ``"given"``.
        backtest: the scores, or None when not scored.
        logged: the logged poses over the horizon (``robot_id, step, ts, x, y, theta``) of the scored
            robots, or None.
        notes: lines for the operator (robots left out, why there is no back-test).
    """

    floor: LakeFloor
    request: FloorRequest
    forecast: pd.DataFrame
    model_seconds: float
    controls_from: str
    backtest: Backtest | None
    logged: pd.DataFrame | None
    notes: list[str] = field(default_factory=list)
    plan_coverage: dict[str, float] | None = None
    """With known inputs: robot -> share of the horizon a plan known at the start covers."""
    plan_situation: dict[str, str] | None = None
    """With known inputs: robot -> its plan situation over the horizon (:meth:`LiveInputs.situations`)."""


def _days(first: pd.Timestamp, last: pd.Timestamp) -> tuple[dt.date, dt.date]:
    return first.tz_convert("UTC").date(), last.tz_convert("UTC").date()


def _us(ts: pd.Timestamp) -> int:
    return int(ts.value // 1000)


def _frame(con, name: str, params: dict) -> pd.DataFrame:
    from pincode.core.sqlfiles import load_sql
    from pincode.lake.views import fetch_consistent

    columns, rows = fetch_consistent(con, load_sql(name), params)
    frame = pd.DataFrame(rows, columns=columns)
    if "robot_id" in frame.columns:
        frame["robot_id"] = frame["robot_id"].astype(str)
    return frame


def lake_time_range(con, lake: Path) -> tuple[pd.Timestamp, pd.Timestamp]:
    """First and last raw pose record of the lake (UTC), from its first and last day partitions.

    Raises:
        DataError: the lake holds no poses.
    """
    from pincode.data.partitions import list_days

    days = list(list_days(lake, "poses"))
    if not days:
        raise DataError(f"--lake {lake}: no poses under {Path(lake) / 'poses'} (run `pincode ingest` first)")
    row = _frame(con, "forecast_time_range", {"first_day": days[0], "last_day": days[-1]}).iloc[0]
    if pd.isna(row["first_ts"]):
        raise DataError(f"--lake {lake}: its poses partitions hold no rows")
    return pd.Timestamp(row["first_ts"]).tz_convert("UTC"), pd.Timestamp(row["last_ts"]).tz_convert("UTC")


def _nearest(con, at: pd.Timestamp, reach_s: float) -> pd.DataFrame:
    """Each robot's raw record nearest to ``at`` within ``reach_s`` of it (``robot_id, ts_us, x, ..., offset_s``)."""
    lo, hi = at - pd.Timedelta(seconds=reach_s), at + pd.Timedelta(seconds=reach_s)
    d0, d1 = _days(lo, hi)
    return _frame(
        con, "forecast_nearest_records", {"at_us": _us(at), "lo_us": _us(lo), "hi_us": _us(hi), "d0": d0, "d1": d1}
    )


def _series(con, at: pd.Timestamp, follow_s: int) -> pd.DataFrame:
    end = at + pd.Timedelta(seconds=follow_s)
    d0, d1 = _days(at, end)
    return _frame(con, "forecast_series_1hz", {"at_us": _us(at), "end_us": _us(end), "d0": d0, "d1": d1})


def read_history(con, at: pd.Timestamp, robots: list[str], history_s: int, series: pd.DataFrame) -> pd.DataFrame:
    """The ``history`` table (:mod:`pincode.forecast.history`) of ``robots`` before ``at``, from ``poses_1hz``.

    Only the rows of the segment each robot is in at ``at`` (its step-0 row in ``series``) are kept,
    or, for a robot without a 1 Hz row at ``at``, those of its latest segment before it.
    """
    lo, hi = at - pd.Timedelta(seconds=history_s), at - pd.Timedelta(seconds=1)
    d0, d1 = _days(lo, hi)
    rows = _frame(
        con, "forecast_history_1hz", {"at_us": _us(at), "lo_us": _us(lo), "hi_us": _us(hi), "d0": d0, "d1": d1}
    )
    rows = rows[rows["robot_id"].isin(set(robots))]
    if rows.empty:
        return rows.drop(columns="segment_id")
    now = series[series["step"] == 0].set_index("robot_id")["segment_id"] if len(series) else pd.Series(dtype=object)
    latest = rows.groupby("robot_id")["segment_id"].last()
    segment = rows["robot_id"].map(lambda r: now.get(r, latest.get(r)))
    kept = rows[rows["segment_id"].to_numpy() == segment.to_numpy()].drop(columns="segment_id")
    for column in SERIES:
        kept[column] = pd.to_numeric(kept[column], errors="coerce").astype(np.float64)
    return kept.reset_index(drop=True)


def _is_whole_second(ts: pd.Timestamp) -> bool:
    return ts.value % 1_000_000_000 == 0


def read_floor(
    con,
    lake: Path,
    at,
    robots: list[str] | None = None,
    start_tolerance_s: float = DEFAULT_TOLERANCE_S,
    follow_s: int = 0,
) -> LakeFloor:
    """The floor at ``at``: each robot's start record (module docstring, step 1).

    Two scans on the happy path, each of the day(s) ``at`` touches: ``poses_1hz`` over
    ``[at, at + follow_s]`` (on a whole second) and the raw records within the tolerance.

    Args:
        con: a connection from :func:`pincode.lake.views.open_lake`.
        lake: the lake root (for messages and its partitions).
        at: the forecast start (anything :func:`pincode.forecast.start.parse_ts` reads).
        robots: the floor's robot ids; None: every robot present at ``at``.
        start_tolerance_s: largest ``|record time - at|`` of a present robot [s].
        follow_s: seconds of the 1 Hz series to read after ``at`` as well (a back-test's horizon).

    Raises:
        PincodeError: ``at`` outside the lake's time range (naming it); a named robot without a
            record within the tolerance (naming it and its nearest record); no robot present.
    """
    at = parse_ts(at)
    first, last = lake_time_range(con, lake)
    slack = pd.Timedelta(seconds=start_tolerance_s)
    if at < first - slack or at > last + slack:
        raise PincodeError(
            f"--at {format_ts(at)} is outside the lake {lake}: its poses run from {format_ts(first)} "
            f"to {format_ts(last)}"
        )
    series = _series(con, at, follow_s) if _is_whole_second(at) else pd.DataFrame(columns=["robot_id", "step"])
    on_grid = series[series["step"] == 0].set_index("robot_id")
    near = _nearest(con, at, start_tolerance_s).set_index("robot_id")
    present = set(on_grid.index) | set(near.index)
    absent: tuple[str, ...] = ()
    if robots is not None:
        wanted = list(dict.fromkeys(str(r) for r in robots))
        missing = [r for r in wanted if r not in present]
        if missing:
            nearest = _nearest(con, at, SEARCH_S)
            raise PincodeError(
                f"robot(s) with no pose record within {start_tolerance_s:g} s of {format_ts(at)} in {lake}: "
                + "; ".join(_where(r, nearest) for r in missing[:5])
                + (f"; and {len(missing) - 5} more" if len(missing) > 5 else "")
            )
    else:
        wanted = sorted(present)
        d0, d1 = _days(at - slack, at + slack)
        absent = tuple(
            r for r in _frame(con, "forecast_robots_on_days", {"d0": d0, "d1": d1})["robot_id"] if r not in present
        )
        if not wanted:
            nearest = _nearest(con, at, SEARCH_S)
            hint = f" (none within {SEARCH_S // 60} min: the lake has no poses around it)"
            if len(nearest):
                closest = nearest.iloc[int(nearest["offset_s"].abs().to_numpy().argmin())]
                hint = f" (the closest is robot {closest.robot_id!r} at {closest.offset_s:+.1f} s)"
            raise PincodeError(
                f"no robot has a pose record within {start_tolerance_s:g} s of {format_ts(at)} in {lake}{hint}"
            )
    rows = []
    for robot in wanted:
        if robot in on_grid.index:
            r = on_grid.loc[robot]
            rows.append((robot, at, r.x, r.y, r.theta, r.v, r.omega, "poses_1hz"))
        else:
            r = near.loc[robot]
            rows.append(
                (robot, pd.Timestamp(int(r.ts_us), unit="us", tz="UTC"), r.x, r.y, r.theta, r.v, r.omega, "poses")
            )
    initial = pd.DataFrame(rows, columns=["robot_id", "ts", "x", "y", "theta", "v", "omega", "source"])
    for column in SERIES:
        initial[column] = pd.to_numeric(initial[column], errors="coerce").astype(np.float64)
    return LakeFloor(
        at=at,
        initial=initial,
        lake_range=(first, last),
        absent=absent,
        series=series[series["robot_id"].isin(set(wanted))].reset_index(drop=True),
    )


def _where(robot: str, nearest: pd.DataFrame) -> str:
    hit = nearest[nearest["robot_id"] == robot]
    if hit.empty:
        return f"{robot!r} (none within {SEARCH_S // 60} min)"
    return f"{robot!r} (nearest {hit['offset_s'].iloc[0]:+.2f} s away)"


def logged_series(series: pd.DataFrame, robot_ids: np.ndarray, horizon_s: int) -> Logged:
    """The :class:`Logged` series of ``robot_ids`` over steps ``0 .. horizon_s`` from ``series`` rows.

    ``series``: ``robot_id, step, x, y, theta, v, omega, segment_id`` (:attr:`LakeFloor.series`).
    A robot's series counts from step 0 while it stays in the segment it had there and no second
    is missing (a gap ends it); beyond that its arrays are NaN.
    """
    n, steps = len(robot_ids), horizon_s + 1
    values = np.full((n, steps, 5), np.nan)
    segment = np.full((n, steps), -1, dtype=np.int64)
    if len(series):
        index = {r: i for i, r in enumerate(robot_ids)}
        rows = series["robot_id"].map(index)
        step = series["step"].to_numpy(np.int64)
        keep = (rows.notna() & (step >= 0) & (step <= horizon_s)).to_numpy()
        r, k = rows[keep].to_numpy(np.int64), step[keep]
        values[r, k] = series.loc[keep, list(SERIES)].to_numpy(np.float64)
        segment[r, k] = series["segment_id"].to_numpy(np.int64)[keep]
    whole = (segment == segment[:, :1]) & (segment[:, :1] >= 0) & np.isfinite(values).all(axis=2)
    broken = ~whole
    covered = np.where(broken.any(axis=1), broken.argmax(axis=1) - 1, horizon_s).astype(np.int64)
    values[np.arange(steps)[None, :] > covered[:, None]] = np.nan
    return Logged(robot_ids=np.asarray(robot_ids), covered_s=covered, poses=values[..., :3], controls=values[..., 3:])


def _coverage_text(logged: Logged, uncovered: np.ndarray) -> str:
    idx = np.flatnonzero(uncovered)
    items = []
    for i in idx[:5]:
        c = int(logged.covered_s[i])
        items.append(f"{str(logged.robot_ids[i])!r} ({'no 1 Hz pose at the start' if c < 0 else f'logged to +{c} s'})")
    return ", ".join(items) + (f" and {len(idx) - 5} more" if len(idx) > 5 else "")


def score(forecast: np.ndarray, unicycle: np.ndarray, truth: np.ndarray, horizon_s: int) -> Backtest:
    """ADE/FDE per horizon (:mod:`pincode.eval.metrics`) of ``(R, T, 3)`` forecasts against ``truth``."""
    from pincode.eval.metrics import MetricAccumulator

    horizons = tuple(sorted({h for h in HORIZONS_S if h <= horizon_s} | {horizon_s}))
    truth_t = torch.as_tensor(truth[None], dtype=torch.float64)
    models, moving = {}, {}
    for name, poses in (("pincode", forecast), ("unicycle", unicycle)):
        acc = MetricAccumulator(horizons)
        acc.update(torch.as_tensor(poses[None], dtype=torch.float64), truth_t)
        result = acc.result()
        models[name] = {h: (result[h].ade_m, result[h].fde_m) for h in horizons}
        moving = {h: result[h].moving for h in horizons}
    return Backtest(horizons_s=horizons, robots=int(truth.shape[0]), moving=moving, models=models)


def forecast_from_lake(
    forecaster: Forecaster,
    lake: str | Path,
    at,
    horizon_s: int = 60,
    robots: list[str] | None = None,
    start_tolerance_s: float = DEFAULT_TOLERANCE_S,
    controls: pd.DataFrame | None = None,
    waypoints: pd.DataFrame | None = None,
    plan: PlanKinematics | None = REST_TO_REST,
    backtest: bool | None = None,
    dt_s: float = 1.0,
    report: Callable[[str], None] | None = None,
    inputs: str = "logged",
    max_age_s: float = DEFAULT_MAX_AGE_S,
) -> LakeForecast:
    """Forecast the floor of ``lake`` at ``at`` and, where the lake can tell, score it (module docstring).

    Args:
        forecaster: the model to forecast with.
        lake: the lake root.
        at: the forecast start (ISO-8601 UTC text, epoch seconds or a Timestamp).
        horizon_s: seconds to forecast.
        robots: the floor (None: every robot present at ``at``, or the robots of ``controls``).
        start_tolerance_s: largest ``|record time - at|`` of a present robot [s].
        controls, waypoints: the controls to forecast on (at most one); neither: the logged ones.
        plan: how waypoints are read (:mod:`pincode.data.plan_controls`).
        backtest: True: score (an error if the lake cannot); False: never; None: whenever it can.
        report: called with a line per stage (progress), e.g. ``click.echo``.
        inputs: without ``controls``/``waypoints``, what the forecast reads: ``known`` (a live
            forecast: the causal start and history and the plans known at ``at``,
            :mod:`pincode.forecast.live`) or ``logged`` (a back-test of the paper's protocol: the
            1 Hz start and the controls the lake logged after ``at``).
        max_age_s: with ``known``, the oldest record [s] a robot's start may come from.

    ``at`` may be ``"latest"``: the lake's newest record, on its whole second.

    Raises:
        PincodeError: ``at`` outside the lake, named robots not near ``at``, logged controls or
            poses that do not cover the horizon where they are needed (each message says what to give).
    """
    from pincode.core.unicycle import integrate_unicycle
    from pincode.lake.views import open_lake

    if controls is not None and waypoints is not None:
        raise PincodeError("give at most one of controls or waypoints (neither: the controls the lake logged)")
    if horizon_s < 1:
        raise PincodeError(f"horizon_s: must be >= 1, got {horizon_s}")
    say = report or (lambda line: None)
    lake = Path(lake)
    if inputs not in ("known", "logged"):
        raise PincodeError(f"inputs: must be known or logged, got {inputs!r}")
    live_inputs = inputs == "known" and controls is None and waypoints is None
    if isinstance(at, str) and at.strip().lower() == "latest":
        from pincode.lake.views import open_lake as _open

        con = _open(lake)
        try:
            at = lake_time_range(con, lake)[1].floor("s")
        finally:
            con.close()
        say(f"--at latest: the lake's newest record, {format_ts(at)}")
    at = parse_ts(at)
    if robots is None and controls is not None and "robot_id" in controls.columns:
        robots = sorted(controls["robot_id"].astype(str).unique())  # the table names the floor
    named = robots is not None
    notes: list[str] = []
    started = time.perf_counter()
    use_logged = controls is None and waypoints is None and not live_inputs
    want_score = backtest is not False
    con = open_lake(lake)
    history = None
    live = None
    try:
        if live_inputs:
            from pincode.forecast.live import read_live_inputs

            live = read_live_inputs(
                con,
                lake,
                at,
                robots,
                horizon_s,
                forecaster.history_s,
                max_age_s,
                getattr(forecaster, "plan_reading", None),
            )
            robots, start_tolerance_s = list(live.initial["robot_id"]), max(start_tolerance_s, max_age_s)
        floor = read_floor(
            con, lake, at, robots, start_tolerance_s, follow_s=horizon_s if use_logged or want_score else 0
        )
        if live is not None:
            history, controls = live.history, live.controls
            floor = dataclasses.replace(floor, initial=live.initial.assign(source="poses"))
        elif forecaster.history_s:
            history = read_history(con, at, list(floor.initial["robot_id"]), forecaster.history_s, floor.series)
    finally:
        con.close()
    by = floor.initial["source"].value_counts()
    if live is not None:
        say(
            f"lake {lake}: {len(floor.initial)} robots at {format_ts(at)} from their newest record at or before it "
            f"(at most {max_age_s:g} s old) in {time.perf_counter() - started:.2f} s"
        )
        say(live.summary())
        notes.append(live.summary())
    else:
        say(
            f"lake {lake}: {len(floor.initial)} robots at {format_ts(at)} "
            f"({int(by.get('poses_1hz', 0))} from poses_1hz, {int(by.get('poses', 0))} from their nearest raw "
            f"record) in {time.perf_counter() - started:.2f} s"
        )
    if floor.absent:
        notes.append(
            f"{len(floor.absent)} robot(s) logged that day have no record within {start_tolerance_s:g} s "
            f"of the start, not forecast: {', '.join(floor.absent[:8])}{' ...' if len(floor.absent) > 8 else ''}"
        )
    logged = None
    if use_logged or want_score:
        if not _is_whole_second(at):
            if use_logged or backtest:
                need = "logged controls" if use_logged else "back-test"
                raise PincodeError(
                    f"--at {format_ts(at)} is not on a whole second: a {need} reads the lake's 1 Hz "
                    "series, which is on whole seconds (give --at on one"
                    + (", or --controls / --waypoints)" if use_logged else ", or --no-backtest)")
                )
            notes.append("no back-test: --at is not on a whole second (the logged 1 Hz poses are)")
        else:
            logged = logged_series(floor.series, floor.initial["robot_id"].to_numpy(str), horizon_s)

    initial = floor.initial.drop(columns="source")
    keep = np.ones(len(initial), dtype=bool)
    if logged is not None:
        uncovered = logged.uncovered()
        if uncovered.any():
            what = (
                f"the lake's logged controls and poses do not cover the {horizon_s} s horizon from {format_ts(at)} "
                f"for {int(uncovered.sum())} robot(s): {_coverage_text(logged, uncovered)}"
            )
            if (logged.covered_s < 0).all():
                what += (
                    f" (the lake has no poses_1hz at {format_ts(at)}: `pincode dataset resample --lake LAKE` writes it)"
                )
            if use_logged and (named or uncovered.all()):
                raise PincodeError(
                    f"{what}; give --controls or --waypoints, a shorter --horizon or an earlier --at"
                    + ("" if uncovered.all() else ", or leave those robots out of --robots")
                )
            if backtest and not use_logged:
                raise PincodeError(
                    f"cannot back-test: {what}; give a shorter --horizon, an earlier --at, or --no-backtest"
                )
            if use_logged:
                keep = ~uncovered
                notes.append(
                    f"{int(uncovered.sum())} robot(s) left out (logged series shorter than the horizon): "
                    f"{_coverage_text(logged, uncovered)}"
                )
            elif not uncovered.all():
                notes.append(f"back-test of the {int((~uncovered).sum())} robot(s) the lake covers only: {what}")
            else:
                notes.append(f"no back-test: {what}")
                logged = None
    if use_logged:
        assert logged is not None  # read above whenever use_logged (or it raised)
        controls = logged.controls_table(keep)
    initial = initial[keep].reset_index(drop=True)
    request = prepare_request(
        initial,
        controls=controls,
        waypoints=waypoints,
        horizon_s=horizon_s,
        plan=plan,
        start=at,
        start_tolerance_s=start_tolerance_s,
        history=history,
        history_s=forecaster.history_s,
    )
    if request.history is not None:
        seconds = np.isfinite(request.history).all(axis=-1).sum(axis=1)
        where = "its records at or before the start" if live is not None else "poses_1hz"
        say(
            f"history: the last {forecaster.history_s} s of each robot from {where} "
            f"({int((seconds == forecaster.history_s).sum())} "
            f"of {len(seconds)} robots complete, {int((seconds == 0).sum())} without any)"
        )
    say(
        f"forecasting {len(request.robot_ids)} robots x {horizon_s} s "
        f"on {'logged' if use_logged else 'known (plans at the start)' if live is not None else 'given'} controls "
        f"({request.alignment.summary()})"
    )
    t = time.perf_counter()
    poses = forecaster.forecast_request(request, dt_s)
    model_seconds = time.perf_counter() - t
    result = forecast_table(request.robot_ids, poses, request.start)
    scores, truth_table = None, None
    if logged is not None and want_score:
        truth = logged.poses[keep]
        scored = np.isfinite(truth).all(axis=(1, 2))  # with given or known controls: the robots the lake covers
        unicycle = integrate_unicycle(torch.tensor(request.pose0[None]), torch.tensor(request.controls[None]), dt_s)[
            0
        ].numpy()
        scores = score(poses[scored], unicycle[scored], truth[scored], horizon_s)
        truth_table = forecast_table(request.robot_ids[scored], truth[scored], request.start)
    return LakeForecast(
        floor=floor,
        request=request,
        forecast=result,
        model_seconds=model_seconds,
        controls_from="logged" if use_logged else "known" if live is not None else "given",
        backtest=scores,
        logged=truth_table,
        notes=notes,
        plan_coverage=None
        if live is None
        else dict(zip(map(str, live.initial["robot_id"]), map(float, live.coverage))),
        plan_situation=None
        if live is None
        else dict(zip(map(str, live.initial["robot_id"]), live.situations(horizon_s))),
    )
