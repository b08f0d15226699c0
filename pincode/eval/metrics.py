"""Forecast error metrics: ADE, FDE, heading error, moving vs standing robots, per-trajectory errors.

Definitions (positions in metres, ``H`` a horizon in seconds, ``n = H / dt`` steps):
- position error ``e[b, r, t] = ||p_hat[b, r, t, :2] - p[b, r, t, :2]||``;
- ``ADE@H`` = mean of ``e`` over windows, robots and ``t = 1 .. n`` (``t = 0`` is the given initial
  state and is not scored); ``FDE@H`` = mean of ``e`` at ``t = n``;
- heading error = mean of ``|wrap(theta_hat - theta)|`` over ``t = 1 .. n`` [rad];
- a robot is *moving* in a window at horizon ``H`` when its ground-truth position gets farther than
  the threshold [m] from where it started within ``t = 0 .. n``, else *standing* (the largest
  displacement, not the path length, which localisation noise inflates for parked robots);
- a trajectory is one robot in one window; its ADE is the mean of ``e`` over ``t = 1 .. n``.
A model's forecast at the longest horizon serves every shorter one: a shorter horizon reads the
prefix, as in the paper. Everything is vectorised; :class:`MetricAccumulator` streams over batches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pincode.core.angles import wrap_angle
from pincode.core.errors import DataError

QUANTILES = (0.5, 0.9, 0.99)


def horizon_steps(horizon_s: float, dt_s: float) -> int:
    """Steps in a horizon; refuses a horizon that is not a whole number of steps."""
    steps = round(horizon_s / dt_s)
    if steps < 1 or abs(steps * dt_s - horizon_s) > 1e-6:
        raise DataError(f"horizon {horizon_s} s must be a positive whole number of {dt_s} s steps")
    return steps


def position_error(pred: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """``(batch, robot, time)`` Euclidean position error [m] of poses ``(batch, robot, time, 3)``."""
    if pred.shape != truth.shape:
        raise DataError(f"prediction shape {tuple(pred.shape)} does not match ground truth {tuple(truth.shape)}")
    return torch.linalg.vector_norm(pred[..., :2] - truth[..., :2], dim=-1)


def heading_error(pred: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """``(batch, robot, time)`` absolute wrapped heading error [rad], in ``[0, pi]``."""
    return wrap_angle(pred[..., 2] - truth[..., 2]).abs()


def ade(pred: torch.Tensor, truth: torch.Tensor, horizon_s: float, dt_s: float = 1.0) -> float:
    """ADE@H [m]: mean position error over windows, robots and ``t = 1 .. H/dt``."""
    n = _check_horizon(pred, horizon_s, dt_s)
    return position_error(pred[:, :, 1 : n + 1], truth[:, :, 1 : n + 1]).mean().item()


def fde(pred: torch.Tensor, truth: torch.Tensor, horizon_s: float, dt_s: float = 1.0) -> float:
    """FDE@H [m]: mean position error at ``t = H/dt``."""
    n = _check_horizon(pred, horizon_s, dt_s)
    return position_error(pred[:, :, n], truth[:, :, n]).mean().item()


def _check_horizon(poses: torch.Tensor, horizon_s: float, dt_s: float) -> int:
    n = horizon_steps(horizon_s, dt_s)
    if n > poses.shape[2] - 1:
        raise DataError(f"horizon {horizon_s} s is longer than the {(poses.shape[2] - 1) * dt_s:g} s of data")
    return n


@dataclass(frozen=True)
class HorizonMetrics:
    """A model's errors at one horizon (all in metres, heading in radians)."""

    ade_m: float
    """Average displacement error over ``t = 1 .. H``."""
    fde_m: float
    """Final displacement error at ``t = H``."""
    heading_rad: float
    """Mean absolute wrapped heading error over ``t = 1 .. H``."""
    ade_moving_m: float | None
    """ADE over moving robots (None when there are none)."""
    ade_standing_m: float | None
    """ADE over standing robots (None when there are none)."""
    moving: int
    """Number of moving trajectories (robot-windows)."""
    standing: int
    """Number of standing trajectories."""
    trajectory_ade_m: np.ndarray
    """Per-trajectory ADE, ``(windows * robots,)`` float64, in window order."""

    def quantiles(self) -> dict[str, float]:
        """Per-trajectory ADE quantiles ``p50, p90, p99`` and ``max``."""
        if self.trajectory_ade_m.size == 0:
            return {}
        q = np.quantile(self.trajectory_ade_m, QUANTILES)
        out = {f"p{round(100 * p)}": float(v) for p, v in zip(QUANTILES, q)}
        out["max"] = float(self.trajectory_ade_m.max())
        return out


class MetricAccumulator:
    """Streams one model's forecasts over batches and summarises them per horizon.

    Args:
        horizons_s: horizons to score [s]; forecasts must cover the longest.
        dt_s: sample spacing [s].
        moving_threshold_m: displacement from the start above which a robot counts as moving [m].
    """

    def __init__(self, horizons_s: tuple[int, ...], dt_s: float = 1.0, moving_threshold_m: float = 0.5) -> None:
        self.horizons_s = tuple(horizons_s)
        self.dt_s = dt_s
        self.threshold = moving_threshold_m
        self.steps = {h: horizon_steps(h, dt_s) for h in self.horizons_s}
        self._sums: dict[int, dict[str, float]] = {h: dict.fromkeys(("fde", "heading"), 0.0) for h in self.horizons_s}
        self._traj: dict[int, list[np.ndarray]] = {h: [] for h in self.horizons_s}
        self._moving: dict[int, list[np.ndarray]] = {h: [] for h in self.horizons_s}
        self.trajectories = 0

    def update(self, pred: torch.Tensor, truth: torch.Tensor) -> None:
        """Add a batch: ``pred`` and ``truth`` ``(batch, robot, time, 3)`` covering the longest horizon."""
        longest = max(self.steps.values())
        if truth.shape[2] - 1 < longest:
            raise DataError(
                f"ground truth covers {(truth.shape[2] - 1) * self.dt_s:g} s, shorter than the "
                f"longest horizon {max(self.horizons_s)} s"
            )
        pred, truth = pred[:, :, : longest + 1].detach(), truth[:, :, : longest + 1].to(pred.dtype)
        err = position_error(pred, truth).double()  # (B, R, T); differences in the input precision
        head = heading_error(pred, truth).double()
        away = torch.linalg.vector_norm(truth[:, :, 1:, :2] - truth[:, :, :1, :2], dim=-1)  # (B, R, T-1)
        reach = torch.cummax(away, dim=2).values  # reach[..., n-1] = largest displacement over 0..n
        cum_err = torch.cumsum(err[:, :, 1:], dim=2)
        for h, n in self.steps.items():
            traj = cum_err[:, :, n - 1] / n  # (B, R)
            self._traj[h].append(traj.reshape(-1).cpu().numpy())
            self._moving[h].append((reach[:, :, n - 1] > self.threshold).reshape(-1).cpu().numpy())
            self._sums[h]["fde"] += err[:, :, n].sum().item()
            self._sums[h]["heading"] += head[:, :, 1 : n + 1].mean(dim=2).sum().item()
        self.trajectories += err.shape[0] * err.shape[1]

    def result(self) -> dict[int, HorizonMetrics]:
        """Metrics per horizon; :class:`DataError` if nothing was added."""
        if self.trajectories == 0:
            raise DataError("no windows to evaluate")
        out = {}
        for h in self.horizons_s:
            traj = np.concatenate(self._traj[h])
            moving = np.concatenate(self._moving[h])
            out[h] = HorizonMetrics(
                ade_m=float(traj.mean()),
                fde_m=self._sums[h]["fde"] / self.trajectories,
                heading_rad=self._sums[h]["heading"] / self.trajectories,
                ade_moving_m=float(traj[moving].mean()) if moving.any() else None,
                ade_standing_m=float(traj[~moving].mean()) if (~moving).any() else None,
                moving=int(moving.sum()),
                standing=int((~moving).sum()),
                trajectory_ade_m=traj,
            )
        return out
