"""Reference controls from plans: waypoints with planned arrival times -> ``(v, omega)`` at 1 Hz.

Between two consecutive waypoints ``k`` and ``k+1`` a robot is assumed to move at constant speed
``v = |p_{k+1} - p_k| / (t_{k+1} - t_k)`` and constant turn rate
``omega = wrap(theta_{k+1} - theta_k) / (t_{k+1} - t_k)``: a straight leg gives ``omega = 0``, a turn in
place ``v = 0``. The piecewise-constant reference is then averaged over each 1 s sample interval
``[t, t + 1)`` (exactly, by integrating the pieces), which is what a logged 1 Hz odometry would show.
Outside the plan the robot stands still.
"""

from __future__ import annotations

import numpy as np


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi] [rad]."""
    wrapped = np.mod(np.asarray(angle) + np.pi, 2 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def controls_from_waypoints(waypoints: np.ndarray, arrival_s: np.ndarray, start_s: float, horizon_s: int) -> np.ndarray:
    """Reference controls for one robot from its plan.

    Args:
        waypoints: ``(K, 3)`` planned ``x, y, theta`` [m, m, rad], in order of arrival.
        arrival_s: ``(K,)`` planned arrival times [s], strictly increasing.
        start_s: time of the forecast's initial state [s] (same clock as ``arrival_s``).
        horizon_s: seconds to forecast; returns ``horizon_s + 1`` samples.

    Returns:
        ``(horizon_s + 1, 2)`` float64 ``v, omega`` [m/s, rad/s]; sample ``i`` is the mean over
        ``[start_s + i, start_s + i + 1)``.

    Raises:
        ValueError: on shape mismatches, non-finite values or times that do not increase.
    """
    waypoints = np.asarray(waypoints, dtype=np.float64)
    arrival_s = np.asarray(arrival_s, dtype=np.float64)
    if waypoints.ndim != 2 or waypoints.shape[1] != 3:
        raise ValueError(f"waypoints must be (K, 3) x, y, theta; got {waypoints.shape}")
    if arrival_s.shape != (waypoints.shape[0],):
        raise ValueError(f"arrival_s must be ({waypoints.shape[0]},) to match the waypoints; got {arrival_s.shape}")
    if not (np.isfinite(waypoints).all() and np.isfinite(arrival_s).all()):
        raise ValueError("waypoints or arrival times contain NaN or infinite values")
    if horizon_s < 0:
        raise ValueError(f"horizon_s must be >= 0, got {horizon_s}")
    out = np.zeros((horizon_s + 1, 2))
    if waypoints.shape[0] < 2:
        return out
    durations = np.diff(arrival_s)
    if (durations <= 0).any():
        bad = int(np.flatnonzero(durations <= 0)[0]) + 1
        raise ValueError(f"arrival times must strictly increase; waypoint {bad} does not")
    speed = np.linalg.norm(np.diff(waypoints[:, :2], axis=0), axis=1) / durations
    turn = wrap_angle(np.diff(waypoints[:, 2])) / durations
    # exact mean of the piecewise-constant signals over each [t, t+1): overlap lengths of intervals
    sample_lo = start_s + np.arange(horizon_s + 1, dtype=np.float64)
    overlap = np.clip(
        np.minimum(sample_lo[:, None] + 1.0, arrival_s[None, 1:]) - np.maximum(sample_lo[:, None], arrival_s[None, :-1]),
        0.0, None,
    )  # (samples, legs) seconds of each leg inside each sample interval
    out[:, 0] = overlap @ speed
    out[:, 1] = overlap @ turn
    return out
