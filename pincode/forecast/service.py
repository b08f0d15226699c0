"""The forecast interface for the floor: ``Forecaster.load(uri).predict(initial, controls | waypoints, horizon_s)``.

One implementation behind three doors (Python here, ``pincode forecast``, the MLflow pyfunc). Tables
use the pose-log column names (docs/input-format.md):

- ``initial``: one row per robot: ``robot_id, x, y, theta`` [m, m, rad], optionally ``ts`` (the
  record's time, UTC; without it steps count from 0) and ``v, omega`` (its logged odometry). The
  records may be a few hundred ms apart, as a fleet database returns each robot's latest pose:
  every robot within ``start_tolerance_s`` of the start (``start``, default the newest ``ts``) is
  brought to it on its own odometry (:mod:`pincode.forecast.start`); one farther is refused;
- ``controls``: ``robot_id, step, v, omega`` [m/s, rad/s] (or ``ts`` instead of ``step``, on whole
  seconds from the start), steps ``0 .. horizon_s`` for every robot;
- ``waypoints``: ``robot_id, x, y, theta, ts`` (planned arrival, UTC or seconds from the start; or
  ``step``: seconds from the start), turned into 1 Hz reference controls by
  :func:`pincode.data.plan_controls.controls_from_waypoints`, read rest to rest (``plan=PlanKinematics()``,
  the default) or at constant rates per leg (``plan=None``).

- ``history`` (only for a model with a history encoder, ``[model] history_s > 0``): each robot's
  logged ``x, y, theta, v, omega`` over the ``history_s`` seconds before the start, with ``step``
  ``-history_s .. -1`` or ``ts`` (:mod:`pincode.forecast.history`); ``pincode forecast --lake --at``
  reads it from the lake.

- ``plan_kind``, ``plan_end_s`` (optional columns of ``initial``, for a model that reads each robot's plan
  context, ``[model] plan_context = true``): the kind of the robot's known plan's last waypoint and when it is
  planned, in seconds from the start (:mod:`pincode.forecast.plan_columns`); ``pincode forecast --lake --at``
  fills them from the lake's plans.

The answer: ``robot_id, step, x, y, theta`` (plus ``ts`` when the start time is known) for steps
``0 .. horizon_s``, the robots in the order of ``initial``.

The serving door (:meth:`Forecaster.predict_frame`, what the MLflow pyfunc calls) takes the same
tables stacked in one frame with a column ``table`` (``initial``, ``controls`` or ``waypoints``), or
the window frame of :data:`WINDOW_COLUMNS` (many windows of a fixed fleet at once).

Any number of robots: a ``per_robot`` model takes them in one call; a ``joint`` model of N robots
gets them in balanced spatial groups of N (:mod:`pincode.data.grouping`), all groups in one
batched call, each group's robots in ``robot_id`` order so the forecast does not depend on the
order of the input rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from pincode.core.channels import POSE
from pincode.core.errors import PincodeError
from pincode.data.grouping import balanced_groups
from pincode.data.plan_controls import PlanKinematics, controls_from_waypoints
from pincode.forecast.history import history_array, require_history
from pincode.forecast.plan_columns import request_plan_context
from pincode.forecast.start import DEFAULT_TOLERANCE_S, StartAlignment, align_starts, common_start, format_ts, to_utc
from pincode.model.history import history_needed_s, reads_plan_context
from pincode.registry.config import TrackingConfig

TABLES = ("initial", "controls", "waypoints", "history")
"""Values of the ``table`` column of a stacked request frame."""
WINDOW_COLUMNS = ("window_id", "robot", "step", "v", "omega", "x0", "y0", "theta0")
"""The window request frame: one row per (window, robot, step); the initial pose read at step 0."""
WINDOW_OUTPUT_COLUMNS = ("window_id", "robot", "step", "x", "y", "theta")
"""Its answer: the forecast pose of every row (step 0: the initial pose as the model reconstructs it)."""
REST_TO_REST = PlanKinematics()


@dataclass(frozen=True)
class FloorRequest:
    """A checked request: every robot at one start, controls on its 1 Hz steps.

    Attributes:
        robot_ids: ``(R,)`` str, in the order of the ``initial`` rows.
        pose0: ``(R, 3)`` ``x, y, theta`` at the start [m, m, rad].
        controls: ``(R, horizon_s + 1, 2)`` ``v, omega`` [m/s, rad/s] at steps ``0 .. horizon_s``.
        alignment: how each robot's record was brought to the start.
        history: ``(R, history_s, 5)`` each robot's past before the start (NaN: not logged), or None.
        plan_context: ``(R, PLAN_CONTEXT_FEATURES)`` each robot's plan context (:mod:`pincode.forecast.plan_columns`),
            or None: the request gave none.
    """

    robot_ids: np.ndarray
    pose0: np.ndarray
    controls: np.ndarray
    alignment: StartAlignment
    history: np.ndarray | None = None
    plan_context: np.ndarray | None = None

    @property
    def horizon_s(self) -> int:
        return int(self.controls.shape[1] - 1)

    @property
    def start(self) -> pd.Timestamp | None:
        return self.alignment.start


def prepare_request(
    initial: pd.DataFrame,
    controls: pd.DataFrame | None = None,
    waypoints: pd.DataFrame | None = None,
    horizon_s: int = 60,
    plan: PlanKinematics | None = REST_TO_REST,
    start=None,
    start_tolerance_s: float = DEFAULT_TOLERANCE_S,
    history: pd.DataFrame | None = None,
    history_s: int = 0,
) -> FloorRequest:
    """Check the tables of a request (module docstring) and bring every robot to one start.

    ``history_s > 0`` (the model's): the ``history`` table becomes ``FloorRequest.history``.

    Raises:
        PincodeError: naming the table, robot and value at fault.
    """
    if (controls is None) == (waypoints is None):
        raise PincodeError("give exactly one of controls or waypoints")
    if horizon_s < 1:
        raise PincodeError(f"horizon_s: must be >= 1, got {horizon_s}")
    robot_ids = _initial_rows(initial)
    t0 = common_start(initial["ts"] if "ts" in initial.columns and initial["ts"].notna().all() else None, start)
    if controls is not None:
        ctrl = _controls_table(controls, robot_ids, horizon_s, t0)
    else:
        ctrl = _controls_from_plan(waypoints, robot_ids, horizon_s, t0, plan)
    require_history(history, history_s)
    alignment = align_starts(initial, start_tolerance_s, start=t0, fallback_rates=ctrl[:, 0])
    past = history_array(history, robot_ids, history_s, alignment.start) if history_s else None
    return FloorRequest(
        robot_ids=robot_ids,
        pose0=alignment.pose,
        controls=ctrl,
        alignment=alignment,
        history=past,
        plan_context=request_plan_context(initial, robot_ids),
    )


def stored_plan_reading(folder: Path) -> PlanKinematics | None:
    """The plan reading a model artifact (or a training folder's ``model``) was trained with, if recorded."""
    import dataclasses
    import json

    for config in (Path(folder) / "config.json", Path(folder) / "model" / "config.json"):
        if config.is_file():
            try:
                stored = json.loads(config.read_text(encoding="utf-8")).get("extra", {}).get("plan_reading")
            except ValueError:
                return None
            if not isinstance(stored, dict):
                return None
            names = {f.name for f in dataclasses.fields(PlanKinematics)}
            return PlanKinematics(**{k: float(v) for k, v in stored.items() if k in names})
    return None


class Forecaster:
    """A loaded model that forecasts a floor of robots.

    Args:
        model: anything with ``forecast(initial_pose (B,R,3), controls (B,R,T,2), dt_s)``; a PINCoDE
            model's ``config`` tells whether it is ``joint`` (fixed N) or ``per_robot``.
        source: where it was loaded from (for messages).
    """

    def __init__(self, model: Any, source: str = "") -> None:
        self.model = model
        self.source = source
        config = getattr(model, "config", None)
        self.joint = getattr(config, "layout", "per_robot") == "joint"
        self.group_size = int(getattr(config, "n_robots", 1)) if self.joint else None
        self.history_s = history_needed_s(model)  # seconds of each robot's past it reads (0: a history is ignored)
        self.plan_reading: PlanKinematics | None = None
        """How plans are read into known-at-t0 references for this model (stored at training, fitted on its
        dataset's train days); None: the default reading."""

    @classmethod
    def load(
        cls, uri: str | Path, tracking: TrackingConfig | None = None, download_dir: str | Path | None = None
    ) -> "Forecaster":
        """Load ``models:/NAME@ALIAS``, ``models:/NAME/VERSION``, a model folder or a training output folder.

        A ``models:/`` URI is downloaded (into ``download_dir``, else a fresh temporary folder) from the
        registry ``tracking`` names (a profile's ``[tracking]``: ``Settings.load(profile).tracking``)."""
        from pincode.eval.models import load_models, resolve_uri

        text = str(uri)
        if text.startswith("models:/"):
            import tempfile

            if tracking is None:
                raise PincodeError(
                    f"--model: {text} is a registry URI: Forecaster.load needs the profile's tracking config "
                    "(tracking=Settings.load(profile).tracking)"
                )
            folder = resolve_uri(text, Path(download_dir or tempfile.mkdtemp(prefix="pincode-model-")), tracking)
        else:
            folder = Path(text)
            if not folder.exists():
                raise PincodeError(f"--model: {folder} does not exist (a model folder or models:/NAME@ALIAS)")
        models, aliases, _ = load_models(folder)
        pincode_models = {name: m for name, m in models.items() if name.startswith("pincode")}
        name = aliases.get("pincode") or (next(iter(pincode_models)) if len(pincode_models) == 1 else None)
        if name is None:
            found = ", ".join(sorted(models)) or "none"
            raise PincodeError(f"--model: {uri} holds no single PINCoDE model to forecast with (found: {found})")
        forecaster = cls(models[name], source=f"{uri} ({name})")
        forecaster.plan_reading = stored_plan_reading(folder)
        return forecaster

    def predict(
        self,
        initial: pd.DataFrame,
        controls: pd.DataFrame | None = None,
        waypoints: pd.DataFrame | None = None,
        horizon_s: int = 60,
        dt_s: float = 1.0,
        plan: PlanKinematics | None = REST_TO_REST,
        start=None,
        start_tolerance_s: float = DEFAULT_TOLERANCE_S,
        history: pd.DataFrame | None = None,
    ) -> pd.DataFrame:
        """Forecast every robot of ``initial`` for ``horizon_s`` seconds; see the module docstring for tables.

        ``plan`` is how waypoints are read (:mod:`pincode.data.plan_controls`): rest to rest with these
        limits, or None for constant rates per leg. ``start`` is the forecast's start time (default:
        the newest ``ts`` of ``initial``); records within ``start_tolerance_s`` [s] of it are brought to it.
        ``history``: the robots' past (module docstring), required by a model with ``history_s > 0``.
        """
        request = prepare_request(
            initial,
            controls=controls,
            waypoints=waypoints,
            horizon_s=horizon_s,
            plan=plan,
            start=start,
            start_tolerance_s=start_tolerance_s,
            history=history,
            history_s=self.history_s,
        )
        return self.predict_request(request, dt_s)

    def predict_request(self, request: FloorRequest, dt_s: float = 1.0) -> pd.DataFrame:
        """The answer table of a :class:`FloorRequest`: ``robot_id, step[, ts], x, y, theta``."""
        return forecast_table(request.robot_ids, self.forecast_request(request, dt_s), request.start)

    def forecast_request(self, request: FloorRequest, dt_s: float = 1.0) -> np.ndarray:
        """``(R, horizon_s + 1, 3)`` forecast poses of a :class:`FloorRequest`, in its robots' order."""
        # robot_id order inside the model, input order outside: the answer does not depend on row order
        order = np.argsort(request.robot_ids, kind="stable")
        history = request.history[order] if request.history is not None else None
        plans = request.plan_context[order] if request.plan_context is not None else None
        return self.forecast_array(request.pose0[order], request.controls[order], dt_s, history, plans)[
            np.argsort(order)
        ]

    def predict_frame(
        self,
        frame: pd.DataFrame,
        horizon_s: int | None = None,
        dt_s: float = 1.0,
        plan: PlanKinematics | None = REST_TO_REST,
    ) -> pd.DataFrame:
        """The serving door: one request frame in, one answer frame out.

        - Stacked tables (a ``table`` column): the rows of ``initial`` and of ``controls`` or
          ``waypoints``, each with that table's columns (others empty); answered as :meth:`predict`,
          ``ts`` as ISO-8601 text. ``horizon_s`` defaults to the controls' last step (required with waypoints).
        - The window frame (:data:`WINDOW_COLUMNS`, no ``table`` column): ``B`` windows of the same ``R``
          robots and steps ``0 .. T-1``, forecast in one batched call; answered with
          :data:`WINDOW_OUTPUT_COLUMNS` sorted by ``window_id, robot, step``.
        """
        if "table" not in frame.columns:
            return self._predict_windows(frame, dt_s)
        kinds = frame["table"].astype(str)
        unknown = sorted(set(kinds) - set(TABLES))
        if unknown:
            raise PincodeError(f"request: unknown table(s) {', '.join(unknown)}; expected {', '.join(TABLES)}")
        parts = {
            k: frame[kinds == k].drop(columns="table").dropna(axis=1, how="all").reset_index(drop=True) for k in TABLES
        }
        if parts["initial"].empty:
            raise PincodeError("request: no 'initial' rows (one per robot: robot_id, x, y, theta)")
        controls = parts["controls"] if not parts["controls"].empty else None
        waypoints = parts["waypoints"] if not parts["waypoints"].empty else None
        # an empty history table is a history of nothing (robots that just started), not a missing one
        history = parts["history"] if (kinds == "history").any() else None
        if horizon_s is None or horizon_s <= 0:
            if controls is None or "step" not in controls.columns:
                raise PincodeError("request: give the horizon_s parameter (it defaults to the controls' last step)")
            horizon_s = int(controls["step"].max())
        if controls is not None and "step" in controls.columns:
            step = controls["step"].to_numpy(np.float64)
            if not np.allclose(step, np.round(step)):
                raise PincodeError("request: controls' step must be whole seconds")
            controls = controls.assign(step=np.round(step).astype(np.int64))
        out = self.predict(
            parts["initial"],
            controls=controls,
            waypoints=waypoints,
            horizon_s=int(horizon_s),
            dt_s=dt_s,
            plan=plan,
            history=history,
        )
        if "ts" in out.columns:
            whole = (out["ts"].dt.microsecond == 0).all()  # a start between seconds keeps its milliseconds
            out["ts"] = out["ts"].dt.strftime("%Y-%m-%dT%H:%M:%SZ" if whole else "%Y-%m-%dT%H:%M:%S.%fZ")
            if not whole:
                out["ts"] = out["ts"].str.replace(r"(\.\d{3})\d{3}Z$", r"\1Z", regex=True)
        return out

    def _predict_windows(self, frame: pd.DataFrame, dt_s: float) -> pd.DataFrame:
        missing = [c for c in WINDOW_COLUMNS if c not in frame.columns]
        if missing:
            raise PincodeError(
                f"request: missing column(s) {', '.join(missing)}; expected {', '.join(WINDOW_COLUMNS)} "
                "or stacked tables with a 'table' column"
            )
        if self.history_s:
            require_history(None, self.history_s, self.source)  # forecast as robots without a past
        df = frame.sort_values(["window_id", "robot", "step"]).reset_index(drop=True)
        B, R, T = (df[c].nunique() for c in ("window_id", "robot", "step"))
        steps = np.unique(df["step"].to_numpy())
        if len(df) != B * R * T or not np.array_equal(steps, np.arange(T)):
            raise PincodeError(
                f"request: need every (window_id, robot, step) once with steps 0..T-1; got {len(df)} rows "
                f"for {B} windows x {R} robots x {T} steps"
            )
        controls = df[["v", "omega"]].to_numpy(np.float32).reshape(B, R, T, 2)
        init = df[["x0", "y0", "theta0"]].to_numpy(np.float32).reshape(B, R, T, 3)[:, :, 0]
        if not (np.isfinite(controls).all() and np.isfinite(init).all()):
            raise PincodeError("request: controls and initial poses must be finite numbers")
        predicted = self.forecast(torch.from_numpy(init.copy()), torch.from_numpy(controls.copy()), float(dt_s))
        poses = predicted.detach().cpu().numpy().reshape(B * R * T, 3).astype(np.float64)
        return pd.DataFrame(
            {
                "window_id": df["window_id"].to_numpy(np.int64),
                "robot": df["robot"].to_numpy(np.int64),
                "step": df["step"].to_numpy(np.int64),
                "x": poses[:, 0],
                "y": poses[:, 1],
                "theta": poses[:, 2],
            }
        )

    def forecast_array(
        self,
        pose0: np.ndarray,
        controls: np.ndarray,
        dt_s: float = 1.0,
        history: np.ndarray | None = None,
        plan_context: np.ndarray | None = None,
    ) -> np.ndarray:
        """``(R, 3)`` initial poses and ``(R, T, 2)`` controls (and ``(R, Hh, 5)`` history, ``(R, F)`` plan
        context) -> ``(R, T, 3)`` poses."""
        pose0_t = torch.as_tensor(pose0, dtype=torch.float32)
        controls_t = torch.as_tensor(controls, dtype=torch.float32)
        history_t = None if history is None else torch.as_tensor(history, dtype=torch.float32)[None]
        plans_t = None if plan_context is None else torch.as_tensor(plan_context, dtype=torch.float32)[None]
        return self.forecast(pose0_t[None], controls_t[None], dt_s, history_t, plans_t)[0].numpy().astype(np.float64)

    def forecast(
        self,
        initial_pose: torch.Tensor,
        controls: torch.Tensor,
        dt_s: float = 1.0,
        history: torch.Tensor | None = None,
        plan_context: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The models' ``forecast(initial_pose, controls, dt_s)`` contract for floors of any size.

        Args:
            initial_pose: ``(B, R, 3)`` poses at t = 0 [m, m, rad] of ``B`` floors of ``R`` robots.
            controls: ``(B, R, T, 2)`` reference ``v, omega`` [m/s, rad/s].
            dt_s: sample spacing [s].
            history: ``(B, R, Hh, 5)`` the robots' past, for a model with a history encoder (per_robot).
            plan_context: ``(B, R, PLAN_CONTEXT_FEATURES)`` the robots' plan contexts, for a model that reads
                them (per_robot); None: nothing known of any robot's plan.

        Returns:
            ``(B, R, T, 3)`` forecast poses. A ``per_robot`` model takes the floors as they are; a
            ``joint`` model of N robots gets each floor in balanced spatial groups of N on the initial
            positions (:func:`pincode.data.grouping.balanced_groups`), the groups of every floor in
            one batched call, each robot's answer from its primary slot.
        """
        initial_pose = torch.as_tensor(initial_pose, dtype=torch.float32)
        controls = torch.as_tensor(controls, dtype=torch.float32)
        with torch.no_grad():
            if not self.joint:
                extra: dict[str, torch.Tensor] = {}
                if self.history_s:
                    require_history(history, self.history_s, self.source)
                    if history is not None:
                        extra["history"] = history
                if plan_context is not None and reads_plan_context(self.model):
                    extra["plan_context"] = plan_context
                return self.model.forecast(initial_pose, controls, dt_s, **extra)
            n, (n_floors, n_robots) = self.group_size, initial_pose.shape[:2]
            assert n is not None  # set for every joint model
            if n_robots < n:
                raise PincodeError(
                    f"the joint model forecasts groups of {n} robots; got only {n_robots} "
                    "(use a per_robot model for smaller fleets)"
                )
            if n_robots == n:
                return self.model.forecast(initial_pose, controls, dt_s)
            positions = initial_pose[..., :2].cpu().numpy()
            groupings = [balanced_groups(positions[b], n) for b in range(n_floors)]
            floor = torch.cat([torch.full((g.n_groups,), b, dtype=torch.int64) for b, g in enumerate(groupings)])
            members = torch.as_tensor(np.concatenate([g.members for g in groupings]))  # (sum G, N)
            grouped = self.model.forecast(
                initial_pose[floor[:, None], members], controls[floor[:, None], members], dt_s
            )
            primary = torch.as_tensor(np.concatenate([g.primary for g in groupings]))
            out = torch.empty(initial_pose.shape[:2] + grouped.shape[2:], dtype=grouped.dtype)
            rows = floor[:, None].expand_as(members)
            out[rows[primary], members[primary]] = grouped[primary]
            return out


def forecast_table(robot_ids: np.ndarray, poses: np.ndarray, start: pd.Timestamp | None) -> pd.DataFrame:
    """``(R, T, 3)`` poses as the answer table ``robot_id, step[, ts], x, y, theta`` (steps ``0 .. T-1``)."""
    steps = np.arange(poses.shape[1])
    out = pd.DataFrame(
        {
            "robot_id": np.repeat(robot_ids, len(steps)),
            "step": np.tile(steps, len(robot_ids)),
            "x": poses[:, :, 0].ravel(),
            "y": poses[:, :, 1].ravel(),
            "theta": poses[:, :, 2].ravel(),
        }
    )
    if start is not None:
        out.insert(2, "ts", start + pd.to_timedelta(out["step"], unit="s"))
    return out


def _initial_rows(initial: pd.DataFrame) -> np.ndarray:
    """The robot ids of the ``initial`` rows, after checking columns, duplicates and finite poses."""
    _require_columns(initial, ("robot_id", "x", "y", "theta"), "initial poses")
    if initial["robot_id"].duplicated().any():
        dup = initial.loc[initial["robot_id"].duplicated(), "robot_id"].iloc[0]
        raise PincodeError(f"initial poses: robot {dup!r} appears more than once")
    robot_ids = initial["robot_id"].astype(str).to_numpy()
    _require_finite(initial[list(POSE)].to_numpy(np.float64), robot_ids, "initial poses")
    return robot_ids


def _controls_table(controls: pd.DataFrame, robot_ids: np.ndarray, horizon_s: int, start) -> np.ndarray:
    _require_columns(controls, ("robot_id", "v", "omega"), "controls")
    frame = controls.assign(robot_id=controls["robot_id"].astype(str))
    if "step" not in frame.columns:
        if "ts" not in frame.columns or start is None:
            raise PincodeError("controls: need a 'step' column, or 'ts' together with a 'ts' in the initial poses")
        offset = (to_utc(frame["ts"], "controls") - start).dt.total_seconds().to_numpy()
        if not np.allclose(offset, np.round(offset)):
            raise PincodeError(
                f"controls: ts must be on whole seconds from the forecast start {format_ts(start)} "
                "(give the start on the controls' grid: --at / start=, or controls by step)"
            )
        frame = frame.assign(step=np.round(offset).astype(np.int64))
    frame = frame[(frame["step"] >= 0) & (frame["step"] <= horizon_s)]
    missing = sorted(set(robot_ids) - set(frame["robot_id"]))
    if missing:
        raise PincodeError(
            f"controls: no controls for robot(s) {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}"
        )
    pivot = frame.set_index(["robot_id", "step"])[["v", "omega"]]
    if pivot.index.duplicated().any():
        robot, step = pivot.index[pivot.index.duplicated()][0]
        raise PincodeError(f"controls: robot {robot!r} has step {step} more than once")
    full = pd.MultiIndex.from_product([robot_ids, np.arange(horizon_s + 1)], names=["robot_id", "step"])
    values = pivot.reindex(full)
    if values.isna().any(axis=None):
        robot, step = values.index[values.isna().any(axis=1)][0]
        raise PincodeError(
            f"controls: robot {robot!r} has no finite (v, omega) at step {step}; "
            f"the horizon of {horizon_s} s needs steps 0..{horizon_s}"
        )
    array = values.to_numpy(np.float64).reshape(len(robot_ids), horizon_s + 1, 2)
    _require_finite(array, robot_ids, "controls")
    return array


def _controls_from_plan(
    waypoints: pd.DataFrame, robot_ids: np.ndarray, horizon_s: int, start, plan: PlanKinematics | None
) -> np.ndarray:
    if "ts" not in waypoints.columns and "step" in waypoints.columns:
        waypoints = waypoints.assign(ts=waypoints["step"].astype(np.float64))
    _require_columns(waypoints, ("robot_id", "x", "y", "theta", "ts"), "waypoints")
    frame = waypoints.assign(robot_id=waypoints["robot_id"].astype(str))
    if pd.api.types.is_numeric_dtype(frame["ts"]):
        seconds = frame["ts"].to_numpy(np.float64)
    else:
        if start is None:
            raise PincodeError("waypoints: timestamps need a 'ts' (start time) in the initial poses")
        seconds = (to_utc(frame["ts"], "waypoints") - start).dt.total_seconds().to_numpy()
    frame = frame.assign(_s=seconds).sort_values(["robot_id", "_s"], kind="stable")
    out = np.zeros((len(robot_ids), horizon_s + 1, 2))
    groups = dict(tuple(frame.groupby("robot_id", sort=False)))
    for i, robot in enumerate(robot_ids):
        legs = groups.get(robot)
        if legs is None:
            continue  # no plan: the robot stands
        try:
            out[i] = controls_from_waypoints(
                legs[list(POSE)].to_numpy(np.float64), legs["_s"].to_numpy(), 0.0, horizon_s, plan
            )
        except ValueError as exc:
            raise PincodeError(f"waypoints of robot {robot!r}: {exc}") from exc
    return out


def _require_columns(frame: pd.DataFrame, columns: tuple[str, ...], what: str) -> None:
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise PincodeError(
            f"{what}: missing column(s) {', '.join(missing)} (have {', '.join(map(str, frame.columns))})"
        )


def _require_finite(values: np.ndarray, robot_ids: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(values.reshape(len(robot_ids), -1)).all(axis=1)
    if bad.any():
        raise PincodeError(f"{what}: NaN or infinite values for robot {robot_ids[np.flatnonzero(bad)[0]]!r}")
