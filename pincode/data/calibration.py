"""Odometry calibration: per-robot (and fleet-wide) scale and bias of the logged ``v, omega``.

The logged odometry is corrected by ``v' = a * v`` and ``omega' = b * omega + c``, where ``a`` is
the scale of ``v`` [-], ``b`` the scale of ``omega`` [-] and ``c`` a constant gyro bias [rad/s].
The three numbers are fitted by least squares on the **train split only**, one step
``k -> k + 1`` of one trajectory (one robot slot of one window) at a time, matching how
:func:`~pincode.core.unicycle.integrate_unicycle` integrates (controls linear in a step):

- heading: ``dtheta_k = wrap(theta_{k+1} - theta_k) ~ b * omega_avg_k * dt + c * dt``;
- distance: ``ds_k = (p_{k+1} - p_k) . (cos theta_mid, sin theta_mid) ~ a * v_avg_k * dt * sinc(dtheta_k / 2)``,

with ``u_avg_k = (u_k + u_{k+1}) / 2`` (the trapezoid), ``theta_mid = theta_k + dtheta_k / 2`` and
``sinc(x) = sin(x) / x``: on an arc of constant curvature the chord is the arc length times
``sinc(dtheta / 2)`` and points along the mid heading, so the fit is exact for the unicycle.

Robust fitting (the logged poses hold localisation jumps):

1. gross gates drop impossible steps: non-finite values; ``|wrap(dtheta - omega_avg dt)| > 1 rad``
   (the gate is on the residual against the raw odometry, not on ``|dtheta|``: the robots turn at
   up to 1.5 rad/s, and truncating on the response itself would bias ``b`` low); a step length
   ``|p_{k+1} - p_k| > 3 max(|v_k|, |v_{k+1}|) dt + 0.5 m``;
2. an ordinary least-squares fit of what is left;
3. one refit without the steps whose residual exceeds ``10 s0 + |prediction|``, where ``s0`` is the
   robust noise floor ``1.4826 * median |residual|`` of the fleet fit (one per equation); a step
   dropped from the heading fit is dropped from the distance fit too (a wrong heading spoils
   ``theta_mid``).

The band is wide on purpose, and there is no Huber reweighting: the forecast's drift over minutes
follows the *mean* error per step, and the odometry's errors are one-sided (slip: the wheels report
more than the robot moves; the 0.3 s trailing average lags at the start and end of every turn), so
anything that pulls toward the median biases the scales. The band is a choice, so it was chosen on
validation days only (test days serve only reported and gated figures, docs/dataset.md): on the
simulator (demo sensors, 20 robots, seed 0, three days: one train day, the fit's, and two val days,
scored every 60 s of window starts; ``python -m pincode.bench.calibration_band --dataset DS
--stride 6``, which refuses ``--split test``) a tight band (``5 s0 + 0.5 |prediction|``, 1.26 % of
the steps) gave 0.942x / 0.870x the unicycle's ADE@60 (fleet / per robot), no trimming 0.905x /
0.832x, this band (0.04 % of the steps) 0.903x / 0.830x. (An earlier measurement had also scored
the test days; on the val days alone the ranking and the choice are the same.)

Each sample should count once, while a dataset's windows overlap (240 s windows sliding 10 s): the
fit reads train windows that do not overlap, chosen greedily by ``start_ts`` from
``index.parquet`` (or, without an index, every ``window_s // slide_s``-th window).

The per-robot fit covers each robot id with at least ``min_steps`` usable *moving* steps
(``|v_avg| > 0.05 m/s`` or ``|omega_avg| > 0.05 rad/s``) whose three numbers are identifiable and
plausible (scales in ``[0.5, 2]``, ``|c| <= 0.2 rad/s``); every other robot, and any robot never
seen in training, uses the fleet fit. The result is stored beside the dataset as
``calibration.json`` (:func:`load_or_fit_calibration`).
"""

from __future__ import annotations

import json
import math
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from pincode.core.angles import wrap_angle
from pincode.core.atomic import write_text_atomic
from pincode.core.errors import DataError

if TYPE_CHECKING:
    from pincode.core.progress import Progress
    from pincode.data.loader import Dataset

CALIBRATION_FILE = "calibration.json"
FORMAT = "pincode-calibration/1"

HEADING_GATE_RAD = 1.0
"""Gross gate: a step whose heading change differs from the raw odometry's by more is dropped [rad]."""
LENGTH_GATE_FACTOR, LENGTH_GATE_M = 3.0, 0.5
"""Gross gate: a step longer than ``3 max(|v|) dt + 0.5 m`` is a localisation jump."""
TRIM_SIGMAS, TRIM_RELATIVE = 10.0, 1.0
"""Refit band: residuals beyond ``10 s0 + 1.0 |prediction|`` are dropped before the refit (chosen on val
days, :mod:`pincode.bench.calibration_band`; the module docstring gives the figures)."""
MOVING_V, MOVING_OMEGA = 0.05, 0.05
"""A step is *moving* when ``|v_avg| > 0.05 m/s`` or ``|omega_avg| > 0.05 rad/s``."""
SCALE_RANGE = (0.5, 2.0)
BIAS_MAX_RADPS = 0.2
"""Plausible fits: both scales within ``SCALE_RANGE``, ``|c| <= BIAS_MAX_RADPS``."""
BATCH_WINDOWS = 512
"""Windows read per batch while fitting (10 robots x 241 samples each: ~25 MB)."""


@dataclass(frozen=True)
class OdometryCalibration:
    """Correction of the logged odometry: ``v' = v_scale * v``, ``omega' = omega_scale * omega + gyro_bias_radps``.

    Attributes:
        v_scale: ``a``, scale of the linear speed [-].
        omega_scale: ``b``, scale of the angular rate [-].
        gyro_bias_radps: ``c``, constant angular-rate offset added after scaling [rad/s].
    """

    v_scale: float = 1.0
    omega_scale: float = 1.0
    gyro_bias_radps: float = 0.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not math.isfinite(value):
                raise ValueError(f"OdometryCalibration.{name} must be finite, got {value}")

    def apply(self, controls: torch.Tensor) -> torch.Tensor:
        """Corrected controls: ``(..., 2)`` ``v, omega`` [m/s, rad/s] -> ``(..., 2)`` (same dtype, device)."""
        if controls.shape[-1:] != (2,):
            raise DataError(f"controls must be (..., 2) v, omega, got {tuple(controls.shape)}")
        return torch.stack(
            (self.v_scale * controls[..., 0], self.omega_scale * controls[..., 1] + self.gyro_bias_radps), dim=-1
        )

    def as_tuple(self) -> tuple[float, float, float]:
        """``(a, b, c)``."""
        return (self.v_scale, self.omega_scale, self.gyro_bias_radps)

    def to_dict(self) -> dict[str, float]:
        """``{field: float}``."""
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> "OdometryCalibration":
        """Inverse of :meth:`to_dict`."""
        return cls(float(d["v_scale"]), float(d["omega_scale"]), float(d["gyro_bias_radps"]))


IDENTITY = OdometryCalibration()
"""The calibration that changes nothing (``a = b = 1``, ``c = 0``)."""


@dataclass
class FleetCalibration:
    """A fleet-wide calibration and the per-robot ones that replace it where a robot had enough data.

    Attributes:
        fleet: one ``(a, b, c)`` for the whole fleet.
        per_robot: robot id (str) -> its own calibration; robots absent here use ``fleet``.
        steps: usable steps of the fleet's heading fit (after gates and trimming).
        robots_fitted: robots with their own calibration (``len(per_robot)``).
        fitted_on: JSON-able description of the fit (``dataset`` id, windows, gates, step counts
            per robot, ...).
    """

    fleet: OdometryCalibration
    per_robot: dict[str, OdometryCalibration] = field(default_factory=dict)
    steps: int = 0
    robots_fitted: int = 0
    fitted_on: dict = field(default_factory=dict)

    def for_robot(self, robot_id: str | None) -> OdometryCalibration:
        """The robot's own calibration, or the fleet's for an unknown (or None) id."""
        return self.per_robot.get(str(robot_id), self.fleet) if robot_id is not None else self.fleet

    def to_dict(self) -> dict:
        """JSON-able form (what ``calibration.json`` holds); ``dataset`` is ``fitted_on["dataset"]``."""
        return {
            "format": FORMAT,
            "dataset": self.fitted_on.get("dataset"),
            "fleet": self.fleet.to_dict(),
            "per_robot": {k: v.to_dict() for k, v in sorted(self.per_robot.items())},
            "steps": int(self.steps),
            "robots_fitted": int(self.robots_fitted),
            "fitted_on": self.fitted_on,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "FleetCalibration":
        """Inverse of :meth:`to_dict`; raises DataError for another format."""
        if d.get("format") != FORMAT:
            raise DataError(f"calibration format {d.get('format')!r}, expected {FORMAT!r}")
        return cls(
            fleet=OdometryCalibration.from_dict(d["fleet"]),
            per_robot={str(k): OdometryCalibration.from_dict(v) for k, v in d["per_robot"].items()},
            steps=int(d["steps"]),
            robots_fitted=int(d["robots_fitted"]),
            fitted_on=dict(d["fitted_on"]),
        )


# --- step terms ----------------------------------------------------------------------------------


@dataclass
class StepTerms:
    """The usable steps of some trajectories, flattened (all arrays ``(steps,)``).

    Attributes:
        omega_dt: ``omega_avg * dt`` [rad], the heading regressor.
        dtheta: observed heading change [rad].
        v_dt: ``v_avg * dt * sinc(dtheta / 2)`` [m], the distance regressor.
        ds: observed signed distance along the mid heading [m].
        moving: whether the step is moving (see ``MOVING_V``, ``MOVING_OMEGA``).
        robot: robot index of the step (int32; meaning is the caller's).
        dropped: steps removed by the gross gates.
    """

    omega_dt: np.ndarray
    dtheta: np.ndarray
    v_dt: np.ndarray
    ds: np.ndarray
    moving: np.ndarray
    robot: np.ndarray
    dropped: int = 0

    @classmethod
    def concat(cls, parts: list["StepTerms"]) -> "StepTerms":
        """All steps of ``parts`` in one."""
        if not parts:
            empty = np.zeros(0)
            return cls(empty, empty, empty, empty, np.zeros(0, bool), np.zeros(0, np.int32))
        cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
        return cls(
            cat("omega_dt"),
            cat("dtheta"),
            cat("v_dt"),
            cat("ds"),
            cat("moving"),
            cat("robot"),
            sum(p.dropped for p in parts),
        )

    def __len__(self) -> int:
        return int(self.dtheta.shape[0])


def step_terms(poses: np.ndarray, controls: np.ndarray, dt_s: float, robot_index: np.ndarray) -> StepTerms:
    """Regressors and observations of every step of ``N`` trajectories, after the gross gates.

    Args:
        poses: ``(N, T, 3)`` logged ``x, y, theta`` [m, m, rad] at spacing ``dt_s``.
        controls: ``(N, T, 2)`` logged ``v, omega`` [m/s, rad/s] at the same samples.
        dt_s: sample spacing [s].
        robot_index: ``(N,)`` integer robot index of each trajectory.

    Returns:
        the :class:`StepTerms` of the ``N * (T - 1)`` steps that pass the gates (float64).
    """
    poses = np.asarray(poses, dtype=np.float64)
    controls = np.asarray(controls, dtype=np.float64)
    robot_index = np.asarray(robot_index)
    if poses.ndim != 3 or poses.shape[-1] != 3 or controls.shape != poses.shape[:2] + (2,):
        raise DataError(f"poses must be (N, T, 3) and controls (N, T, 2), got {poses.shape} and {controls.shape}")
    if robot_index.shape != poses.shape[:1]:
        raise DataError(f"robot_index must be (N,) = ({poses.shape[0]},), got {robot_index.shape}")
    if not dt_s > 0:
        raise DataError(f"dt_s must be > 0, got {dt_s}")
    dtheta = wrap_angle(poses[:, 1:, 2] - poses[:, :-1, 2])  # (N, T-1)
    mid = poses[:, :-1, 2] + 0.5 * dtheta
    dx, dy = poses[:, 1:, 0] - poses[:, :-1, 0], poses[:, 1:, 1] - poses[:, :-1, 1]
    ds = dx * np.cos(mid) + dy * np.sin(mid)
    avg = 0.5 * (controls[:, 1:] + controls[:, :-1])  # (N, T-1, 2) trapezoid
    omega_dt = avg[..., 1] * dt_s
    v_dt = avg[..., 0] * dt_s * np.sinc(dtheta / (2 * np.pi))  # np.sinc(x) = sin(pi x) / (pi x)
    v_max = np.maximum(np.abs(controls[:, 1:, 0]), np.abs(controls[:, :-1, 0]))
    with np.errstate(invalid="ignore"):
        ok = (
            np.isfinite(dtheta)
            & np.isfinite(ds)
            & np.isfinite(omega_dt)
            & np.isfinite(v_dt)
            & (np.abs(wrap_angle(dtheta - omega_dt)) <= HEADING_GATE_RAD)
            & (np.hypot(dx, dy) <= LENGTH_GATE_FACTOR * v_max * dt_s + LENGTH_GATE_M)
        )
    moving = (np.abs(avg[..., 0]) > MOVING_V) | (np.abs(avg[..., 1]) > MOVING_OMEGA)
    robot = np.broadcast_to(robot_index.astype(np.int32)[:, None], ok.shape)
    return StepTerms(omega_dt[ok], dtheta[ok], v_dt[ok], ds[ok], moving[ok], robot[ok], int(ok.size - ok.sum()))


# --- the fit -------------------------------------------------------------------------------------


def _grouped_lsq(terms: StepTerms, group: np.ndarray, n_groups: int, keep_h: np.ndarray, keep_d: np.ndarray):
    """Per-group least squares: ``dtheta ~ b omega_dt + c dt`` and ``ds ~ a v_dt``.

    Returns ``a, b, u`` (``u = c dt``) as ``(n_groups,)`` arrays, NaN where not identifiable.
    """

    def total(x: np.ndarray | None, keep: np.ndarray) -> np.ndarray:
        return np.bincount(group[keep], weights=None if x is None else x[keep], minlength=n_groups)

    x, y = terms.omega_dt, terms.dtheta
    n, sx, sy, sxx, sxy = (
        total(None, keep_h).astype(np.float64),
        total(x, keep_h),
        total(y, keep_h),
        total(x * x, keep_h),
        total(x * y, keep_h),
    )
    det = n * sxx - sx * sx  # n * sum (x - mean x)^2
    with np.errstate(invalid="ignore", divide="ignore"):
        spread = np.where(n > 0, det / np.maximum(n, 1), 0.0)  # centred energy of omega_dt [rad^2]
        b = np.where(spread > 1e-6, (n * sxy - sx * sy) / det, np.nan)
        u = np.where(spread > 1e-6, (sxx * sy - sx * sxy) / det, np.nan)
        vv, vs = total(terms.v_dt * terms.v_dt, keep_d), total(terms.v_dt * terms.ds, keep_d)
        a = np.where(vv > 1e-6, vs / vv, np.nan)
    return a, b, u


def _robust_scale(r: np.ndarray) -> float:
    return max(1.4826 * float(np.median(np.abs(r))), 1e-6) if r.size else 1e-6


def _two_pass(terms: StepTerms, group: np.ndarray, n_groups: int, dt_s: float, floor: tuple[float, float] | None):
    """Gated least squares, then one refit without the residuals outside the trim band.

    Returns ``a, b, c`` per group (NaN where not identifiable), the kept masks and the noise floors.
    """
    all_h = np.ones(len(terms), dtype=bool)
    all_d = all_h & (terms.v_dt != 0)
    a, b, u = _grouped_lsq(terms, group, n_groups, all_h, all_d)
    # residuals against each group's first fit (identity where a group's number is not identifiable)
    pred_h = np.nan_to_num(b, nan=1.0)[group] * terms.omega_dt + np.nan_to_num(u, nan=0.0)[group]
    pred_d = np.nan_to_num(a, nan=1.0)[group] * terms.v_dt
    r_h, r_d = terms.dtheta - pred_h, terms.ds - pred_d
    if floor is None:
        floor = (_robust_scale(r_h), _robust_scale(r_d[all_d]))
    keep_h = np.abs(r_h) <= TRIM_SIGMAS * floor[0] + TRIM_RELATIVE * np.abs(pred_h)
    # a heading outlier also spoils the distance terms (theta_mid and the sinc): drop it from both
    keep_d = all_d & keep_h & (np.abs(r_d) <= TRIM_SIGMAS * floor[1] + TRIM_RELATIVE * np.abs(pred_d))
    a, b, u = _grouped_lsq(terms, group, n_groups, keep_h, keep_d)
    return a, b, u / dt_s, keep_h, keep_d, floor


def _plausible(a: float, b: float, c: float) -> bool:
    lo, hi = SCALE_RANGE
    return bool(np.isfinite([a, b, c]).all() and lo <= a <= hi and lo <= b <= hi and abs(c) <= BIAS_MAX_RADPS)


@dataclass(frozen=True)
class StepFit:
    """Result of :func:`fit_step_terms`.

    Attributes:
        fleet: the fleet-wide calibration.
        per_robot: robot index -> calibration, for the robots that qualified.
        moving_steps: robot index -> usable moving steps (every robot seen).
        steps: usable steps in the fleet's heading fit after trimming.
        trimmed: ``{"heading": n, "distance": n}`` steps removed by the trim band (fleet fit).
        noise_floor: ``{"heading_rad": s0, "distance_m": s0}`` of the fleet fit.
        fleet_fallback: fleet numbers that could not be identified and were left at identity.
    """

    fleet: OdometryCalibration
    per_robot: dict[int, OdometryCalibration]
    moving_steps: dict[int, int]
    steps: int
    trimmed: dict[str, int]
    noise_floor: dict[str, float]
    fleet_fallback: tuple[str, ...]


def fit_step_terms(terms: StepTerms, min_steps: int = 600, dt_s: float = 1.0) -> StepFit:
    """Fleet and per-robot calibrations from gated steps (see the module docstring for the method).

    Raises:
        DataError: no usable step at all.
    """
    if len(terms) == 0:
        raise DataError("calibration: no usable step (every step failed the gates, or no train data)")
    zeros = np.zeros(len(terms), dtype=np.int64)
    fa, fb, fc, keep_h, keep_d, floor = _two_pass(terms, zeros, 1, dt_s, None)
    fallback: list[str] = []
    a, b, c = float(fa[0]), float(fb[0]), float(fc[0])
    if not np.isfinite(b):  # no turning in the data: keep b = 1, c = mean residual heading rate
        b, fallback = 1.0, fallback + ["omega_scale"]
        c = float(np.mean(terms.dtheta[keep_h] - terms.omega_dt[keep_h])) / dt_s if keep_h.any() else 0.0
    if not np.isfinite(a):
        a, fallback = 1.0, fallback + ["v_scale"]
    fleet = OdometryCalibration(a, b, c)

    robots = terms.robot.astype(np.int64)
    n_groups = int(robots.max()) + 1 if robots.size else 0
    moving = np.bincount(robots[terms.moving], minlength=n_groups)
    ra, rb, rc, _, _, _ = _two_pass(terms, robots, n_groups, dt_s, floor)
    per_robot = {
        g: OdometryCalibration(float(ra[g]), float(rb[g]), float(rc[g]))
        for g in range(n_groups)
        if moving[g] >= min_steps and _plausible(ra[g], rb[g], rc[g])
    }
    seen = np.unique(robots)
    return StepFit(
        fleet=fleet,
        per_robot=per_robot,
        moving_steps={int(g): int(moving[g]) for g in seen},
        steps=int(keep_h.sum()),
        trimmed={"heading": int((~keep_h).sum()), "distance": int(((terms.v_dt != 0) & ~keep_d).sum())},
        noise_floor={"heading_rad": floor[0], "distance_m": floor[1]},
        fleet_fallback=tuple(fallback),
    )


def fit_steps(
    poses: np.ndarray, controls: np.ndarray, dt_s: float, robot_index: np.ndarray, min_steps: int = 600
) -> StepFit:
    """Calibrate from trajectories held in memory (a pure function; :func:`fit_calibration` streams).

    Args:
        poses: ``(N, T, 3)`` logged poses [m, m, rad]; one row per trajectory (robot slot of a window).
        controls: ``(N, T, 2)`` logged ``v, omega`` [m/s, rad/s].
        dt_s: sample spacing [s].
        robot_index: ``(N,)`` non-negative integer robot of each trajectory.
        min_steps: usable moving steps a robot needs for its own calibration.

    Returns:
        :class:`StepFit` (per-robot entries keyed by ``robot_index`` values).
    """
    return fit_step_terms(step_terms(poses, controls, dt_s, robot_index), min_steps, dt_s)


# --- the dataset side ----------------------------------------------------------------------------


@dataclass(frozen=True)
class IndexColumns:
    """The columns of ``index.parquet`` the calibration needs, decoded to arrays.

    Attributes:
        window_id: ``(n,)`` int64 global window ids.
        start_s: ``(n,)`` int64 first sample, epoch seconds.
        robot_code: ``(n, N)`` int32 code of each slot's robot into ``robots``.
        robots: the robot ids (str), indexed by code.
    """

    window_id: np.ndarray
    start_s: np.ndarray
    robot_code: np.ndarray
    robots: list[str]

    def robot_ids(self) -> dict[int, list[str]]:
        """Global window id -> robot id of each slot."""
        names = np.asarray(self.robots, dtype=object)
        return {int(w): names[c].tolist() for w, c in zip(self.window_id, self.robot_code)}


def read_window_index(dataset: "Dataset") -> IndexColumns | None:
    """``<dataset>/index.parquet`` decoded (vectorised), or None where the folder has no index."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    path = Path(dataset.path) / "index.parquet"
    if not path.is_file():
        return None
    table = pq.read_table(path, columns=["window_id", "start_ts", "robot_ids"])
    lists = table.column("robot_ids").combine_chunks()
    lengths = pc.list_value_length(lists).to_numpy(zero_copy_only=False)
    if lengths.size and (lengths != lengths[0]).any():
        raise DataError(f"{path}: robot_ids lists differ in length ({sorted(set(lengths.tolist()))})")
    width = int(lengths[0]) if lengths.size else 0
    encoded = pc.dictionary_encode(pc.cast(lists.flatten(), pa.string()))
    codes = encoded.indices.to_numpy(zero_copy_only=False).astype(np.int32).reshape(-1, width)
    start = pc.cast(table.column("start_ts"), pa.timestamp("us", tz="UTC")).combine_chunks()
    start_s = pc.cast(start, pa.int64()).to_numpy(zero_copy_only=False) // 1_000_000
    return IndexColumns(
        window_id=table.column("window_id").to_numpy().astype(np.int64),
        start_s=start_s,
        robot_code=codes,
        robots=[str(r) for r in encoded.dictionary.to_pylist()],
    )


def window_robot_ids(dataset: "Dataset") -> dict[int, list[str]] | None:
    """Global window id -> robot id (str) of each slot, from ``index.parquet`` (None without one)."""
    index = read_window_index(dataset)
    return None if index is None else index.robot_ids()


def disjoint_windows(start_s: np.ndarray, window_s: int) -> np.ndarray:
    """Positions of windows that do not overlap, chosen greedily in order of ``start_s (n,)`` [s]."""
    chosen, next_free = [], -np.inf
    for i in np.argsort(start_s, kind="stable"):
        if start_s[i] >= next_free:
            chosen.append(i)
            next_free = start_s[i] + window_s
    return np.sort(np.asarray(chosen, dtype=np.int64))


def fit_calibration(dataset: "Dataset", min_steps: int = 600, progress: "Progress | None" = None) -> FleetCalibration:
    """Fit the fleet and per-robot calibrations on the dataset's train split (non-overlapping windows).

    Args:
        dataset: an opened :class:`~pincode.data.loader.Dataset`.
        min_steps: usable moving steps a robot needs for its own calibration (else the fleet's).
        progress: optional counter of windows read.

    Returns:
        the :class:`FleetCalibration`; without ``index.parquet`` robots are unknown and only the
        fleet fit is made.

    Raises:
        DataError: no train split, or no usable step.
    """
    from pincode.core.channels import DT_S

    if min_steps < 1:
        raise ValueError(f"min_steps must be >= 1, got {min_steps}")
    t0 = time.monotonic()
    n_train, first = dataset.n_windows("train"), dataset.first_window_id("train")
    if n_train == 0:
        raise DataError(f"dataset {dataset.id}: no train window to calibrate on")
    index = read_window_index(dataset)
    window_s = int(dataset.manifest["window_s"])
    if index is not None:
        row_of = np.full(int(index.window_id.max()) + 1, -1, dtype=np.int64)
        row_of[index.window_id] = np.arange(index.window_id.shape[0])
        rows = row_of[np.arange(first, first + n_train)]
        if (rows < 0).any():
            raise DataError(f"{dataset.path}/index.parquet lacks train window ids {first}..{first + n_train - 1}")
        positions = disjoint_windows(index.start_s[rows], window_s)
        how = "non-overlapping by start_ts"
    else:
        slide = dataset.manifest.get("slide_s")
        stride = max(window_s // int(slide), 1) if slide else 1
        positions = np.arange(0, n_train, stride, dtype=np.int64)
        how = f"window stride {stride} (no index.parquet)"
    if progress is not None:
        progress.total = (progress.total or 0) + int(positions.shape[0])

    parts = []
    for lo in range(0, positions.shape[0], BATCH_WINDOWS):
        idx = positions[lo : lo + BATCH_WINDOWS]
        batch = dataset.take("train", idx, window_s)
        b, r, t, _ = batch.poses.shape
        if index is not None:
            codes = index.robot_code[rows[idx]]
            if codes.shape[1] != r:
                raise DataError(
                    f"dataset {dataset.id}: index.parquet has {codes.shape[1]} robots per window, the windows {r}"
                )
        else:
            codes = np.zeros((b, r), dtype=np.int32)
        parts.append(
            step_terms(
                batch.poses.numpy().reshape(b * r, t, 3),
                batch.controls.numpy().reshape(b * r, t, 2),
                DT_S,
                codes.reshape(-1),
            )
        )
        if progress is not None:
            progress.update(int(idx.shape[0]), note="calibration")
    terms = StepTerms.concat(parts)
    del parts  # ~37 bytes per step: do not hold the steps twice while fitting
    fit = fit_step_terms(terms, min_steps, DT_S)
    names = index.robots if index is not None else None
    per_robot = {names[g]: cal for g, cal in fit.per_robot.items()} if names is not None else {}
    fitted_on = {
        "dataset": dataset.id,
        "split": "train",
        "dt_s": DT_S,
        "min_steps": int(min_steps),
        "windows": int(positions.shape[0]),
        "train_windows": int(n_train),
        "selection": how,
        "steps_gated": len(terms),
        "dropped_gross": int(terms.dropped),
        "trimmed": fit.trimmed,
        "noise_floor": fit.noise_floor,
        "fleet_fallback": list(fit.fleet_fallback),
        "robust": "gross gates (|dtheta - omega dt| > 1 rad, step > 3 max|v| dt + 0.5 m), least squares, "
        f"one refit without residuals beyond {TRIM_SIGMAS:g} s0 + {TRIM_RELATIVE:g} |prediction|",
        "moving_steps": dict(sorted((names[g], n) for g, n in fit.moving_steps.items())) if names is not None else {},
        "seconds": round(time.monotonic() - t0, 3),
    }
    return FleetCalibration(
        fleet=fit.fleet, per_robot=per_robot, steps=fit.steps, robots_fitted=len(per_robot), fitted_on=fitted_on
    )


def load_or_fit_calibration(
    dataset: "Dataset", min_steps: int = 600, progress: "Progress | None" = None
) -> FleetCalibration:
    """The dataset's stored ``calibration.json`` if it was fitted on this dataset id (and ``min_steps``),
    else a fresh :func:`fit_calibration`, written there atomically.

    A dataset folder that cannot be written (read-only) gives a warning and the unsaved fit.
    """
    path = Path(dataset.path) / CALIBRATION_FILE
    if path.is_file():
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            if (
                doc.get("dataset") == dataset.id
                and doc.get("format") == FORMAT
                and doc.get("fitted_on", {}).get("min_steps") == min_steps
            ):
                return FleetCalibration.from_dict(doc)
        except (ValueError, KeyError, TypeError, DataError):
            pass  # unreadable or stale: fit again and replace it
    calibration = fit_calibration(dataset, min_steps=min_steps, progress=progress)
    try:
        write_text_atomic(path, json.dumps(calibration.to_dict(), indent=1))
    except OSError as exc:
        warnings.warn(f"could not store the calibration in {path}: {exc}", stacklevel=2)
    return calibration
