"""Reference controls from plans: waypoints with planned arrival times -> ``(v, omega)`` at 1 Hz.

Two readings of a leg from waypoint ``k`` to ``k+1`` (planned arrival times ``t_k < t_{k+1}``):

- ``kinematics=None`` (constant rates): the robot moves the whole leg at constant speed
  ``v = |p_{k+1} - p_k| / (t_{k+1} - t_k)`` and turn rate ``omega = wrap(theta_{k+1} - theta_k) / (t_{k+1} - t_k)``;
  a straight leg gives ``omega = 0``, a turn in place ``v = 0``. A leg that both turns and drives
  becomes an arc, so it does not end on the waypoint.
- ``kinematics=PlanKinematics(...)`` (rest to rest, how the simulator's planner and most AMR
  planners move): the robot waits at waypoint ``k``, rotates in place to ``theta_{k+1}`` (a trapezoidal
  rate profile), then drives straight along ``theta_{k+1}`` (trapezoidal speed profile; backwards when
  the displacement points against it) and comes to rest on ``p_{k+1}`` exactly at ``t_{k+1}``. The
  profile at the limits is stretched in time to fill the leg, up to ``max_stretch`` (a loaded, slower
  robot); a leg with more time than that waits first for the rest; one with less than the limits
  need runs proportionally faster. The plan's waypoints are where it
  rests (a turn, a queue slot, a station), so its headings are the headings of arrival.

Either continuous reference is averaged exactly over the 1 s interval centred on each sample,
``[t - 0.5, t + 0.5)`` (the difference of the covered distance and angle at the interval's ends): to
second order the rate at ``t``, which is what the logged 1 Hz odometry (resampled to whole seconds)
holds and what the models integrate with the controls interpolated between samples. An interval
``[t, t + 1)`` would put every plan half a second early. The samples' sum is the plan's distance and
turn exactly. Outside the plan the robot stands still.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pincode.core.angles import wrap_angle
from pincode.core.config import require


@dataclass(frozen=True)
class PlanKinematics:
    """Rate limits of the rest-to-rest reading of a plan (defaults: the simulator's planned profiles,
    90 % of its drive limits ``v_max = 1.5``, ``a_max = 1.0``, ``omega_max = 1.5``, ``alpha_max = 2.5``)."""

    v_mps: float = 1.35
    """Cruise speed [m/s]."""
    a_mps2: float = 0.9
    """Linear acceleration and deceleration [m/s^2]."""
    omega_radps: float = 1.35
    """Cruise turn rate of an in-place rotation [rad/s]."""
    alpha_radps2: float = 2.25
    """Angular acceleration and deceleration [rad/s^2]."""
    max_stretch: float = 1.0 / 0.7
    """Slowest plausible run of a leg, as a multiple of its duration at the limits: a leg with more
    time than that waits first for the excess (a queue, a dwell), one with less runs its profile
    stretched to fill the time (slower). The simulator runs loaded robots at 0.7 of the limits: 1/0.7."""
    lag_s: float = 0.0
    """How far a robot runs behind its plan [s] (controller and actuator lag, the settle at each stop):
    the reference at ``t`` is the plan's at ``t - lag_s``. 0 reads the plan as timed;
    :mod:`pincode.data.plan_reading` fits it on a dataset's train days."""
    anchor_below_mps: float = 0.0
    """Re-anchor the leg in progress at ``t0`` on the robot's own pose when its newest record's speed
    ``|v|`` is below this [m/s]: a robot standing (or turning in place) while its plan has it under way
    runs behind the plan, so the rest of that leg is read from where it is, from ``t0`` to the leg's
    planned arrival (its remaining turn from its own heading, its remaining drive from its own
    position). 0 never re-anchors (the leg is read from its planned origin and time, which also suits a
    robot cruising on schedule); :mod:`pincode.data.plan_reading` fits it on the train days."""
    half_turn_sign: float = 1.0
    """Direction of a half turn (a heading change of ``pi``, ambiguous in headings wrapped to
    ``(-pi, pi]``): ``+1`` counter-clockwise (the simulator's planner), ``-1`` clockwise."""

    def __post_init__(self) -> None:
        require(
            np.isfinite(self.max_stretch) and self.max_stretch >= 1.0,
            f"max_stretch must be a number >= 1, got {self.max_stretch!r}",
        )
        require(
            np.isfinite(self.lag_s) and 0.0 <= self.lag_s <= 10.0,
            f"lag_s must be a number of seconds in [0, 10], got {self.lag_s!r}",
        )
        require(
            np.isfinite(self.anchor_below_mps) and self.anchor_below_mps >= 0.0,
            f"anchor_below_mps must be a speed >= 0 [m/s], got {self.anchor_below_mps!r}",
        )
        require(self.half_turn_sign in (-1.0, 1.0), f"half_turn_sign must be +1 or -1, got {self.half_turn_sign!r}")
        for name in ("v_mps", "a_mps2", "omega_radps", "alpha_radps2"):
            value = getattr(self, name)
            require(np.isfinite(value) and value > 0, f"{name} must be a positive number, got {value!r}")


HALF_TURN_TOL_RAD = 1e-3
"""A wrapped heading change within this of ``pi`` is a half turn (:attr:`PlanKinematics.half_turn_sign`)."""


def _turns(headings: np.ndarray, sign: float) -> np.ndarray:
    """``(..., K - 1)`` rotation of each leg from ``(..., K)`` arrival headings [rad]: the wrapped difference,
    a half turn read in the direction ``sign``."""
    turn = wrap_angle(np.diff(headings, axis=-1))
    return np.where(np.abs(np.abs(turn) - np.pi) < HALF_TURN_TOL_RAD, sign * np.pi, turn)


def _trapezoid(distance: np.ndarray, rate: float, accel: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest moves of ``distance`` (>= 0): duration ``T`` [s], ramp time ``ta`` [s], peak rate ``vp``."""
    triangular = distance < rate * rate / accel
    peak = np.where(triangular, np.sqrt(accel * distance), rate)
    ramp = peak / accel
    duration = np.where(triangular, 2.0 * ramp, distance / rate + rate / accel)
    return duration, ramp, peak


def _progress(
    tau: np.ndarray, distance: np.ndarray, duration: np.ndarray, ramp: np.ndarray, peak: np.ndarray, accel: float
) -> np.ndarray:
    """Distance covered at local times ``tau`` [s] of a trapezoidal move (clipped to ``[0, duration]``)."""
    tau = np.clip(tau, 0.0, duration)
    up = 0.5 * accel * tau * tau
    cruise = 0.5 * accel * ramp * ramp + peak * (tau - ramp)
    down = distance - 0.5 * accel * (duration - tau) ** 2
    return np.where(tau < ramp, up, np.where(tau < duration - ramp, cruise, down))


def _rest_to_rest(
    waypoints: np.ndarray, arrival_s: np.ndarray, boundaries: np.ndarray, kin: PlanKinematics
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance [m] and angle [rad] covered by ``boundaries`` [s] (wait, rotate, drive per leg)."""
    turn = _turns(waypoints[:, 2], kin.half_turn_sign)  # (legs,) rotation at the start of each leg
    heading = waypoints[1:, 2]
    step = np.diff(waypoints[:, :2], axis=0)
    drive = step[:, 0] * np.cos(heading) + step[:, 1] * np.sin(heading)  # signed, along the arrival heading
    t_rot, ta_rot, vp_rot = _trapezoid(np.abs(turn), kin.omega_radps, kin.alpha_radps2)
    t_drv, ta_drv, vp_drv = _trapezoid(np.abs(drive), kin.v_mps, kin.a_mps2)
    available = np.diff(arrival_s)
    need = t_rot + t_drv
    # time factor of the profile: < 1 runs faster to arrive on time, up to max_stretch runs slower, beyond waits
    stretch = np.where(need > 0, np.minimum(available / np.where(need > 0, need, 1.0), kin.max_stretch), 1.0)
    begin = arrival_s[1:] - need * stretch  # after the wait
    local = (boundaries[:, None] - begin[None, :]) / stretch[None, :]  # (samples, legs) profile time [s]
    angle = np.sign(turn) * _progress(local, np.abs(turn), t_rot, ta_rot, vp_rot, kin.alpha_radps2)
    dist = np.sign(drive) * _progress(local - t_rot, np.abs(drive), t_drv, ta_drv, vp_drv, kin.a_mps2)
    return dist.sum(axis=1), angle.sum(axis=1)


def controls_from_waypoints(
    waypoints: np.ndarray,
    arrival_s: np.ndarray,
    start_s: float,
    horizon_s: int,
    kinematics: PlanKinematics | None = None,
) -> np.ndarray:
    """Reference controls for one robot from its plan.

    Args:
        waypoints: ``(K, 3)`` planned ``x, y, theta`` [m, m, rad], in order of arrival.
        arrival_s: ``(K,)`` planned arrival times [s], strictly increasing.
        start_s: time of the forecast's initial state [s] (same clock as ``arrival_s``).
        horizon_s: seconds to forecast; returns ``horizon_s + 1`` samples.
        kinematics: None reads each leg at constant rates; limits read it rest to rest (module docstring).

    Returns:
        ``(horizon_s + 1, 2)`` float64 ``v, omega`` [m/s, rad/s]; sample ``i`` is the mean over
        ``[start_s + i - 0.5, start_s + i + 0.5)``.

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
    if kinematics is not None:
        boundaries = start_s - kinematics.lag_s - 0.5 + np.arange(horizon_s + 2, dtype=np.float64)
        dist, angle = _rest_to_rest(waypoints, arrival_s, boundaries, kinematics)
        out[:, 0], out[:, 1] = np.diff(dist), np.diff(angle)
        return out
    speed = np.linalg.norm(np.diff(waypoints[:, :2], axis=0), axis=1) / durations
    turn = wrap_angle(np.diff(waypoints[:, 2])) / durations
    # exact mean of the piecewise-constant signals over each [t, t+1): overlap lengths of intervals
    sample_lo = start_s - 0.5 + np.arange(horizon_s + 1, dtype=np.float64)
    overlap = np.clip(
        np.minimum(sample_lo[:, None] + 1.0, arrival_s[None, 1:])
        - np.maximum(sample_lo[:, None], arrival_s[None, :-1]),
        0.0,
        None,
    )  # (samples, legs) seconds of each leg inside each sample interval
    out[:, 0] = overlap @ speed
    out[:, 1] = overlap @ turn
    return out


def rest_to_rest_batch(
    waypoints: np.ndarray, arrival_s: np.ndarray, start_s: np.ndarray, horizon_s: int, kinematics: PlanKinematics
) -> np.ndarray:
    """:func:`controls_from_waypoints` read rest to rest for ``P`` plans at once (padded legs).

    Args:
        waypoints: ``(P, K, 3)`` ``x, y, theta`` per plan; a plan with fewer waypoints repeats its last
            one (a padded leg has no turn and no drive, so it adds nothing).
        arrival_s: ``(P, K)`` planned arrivals, non-decreasing; padded ones repeat the last.
        start_s: ``(P,)`` each plan's forecast start [s].
        horizon_s: seconds to forecast.
        kinematics: the rest-to-rest limits.

    Returns:
        ``(P, horizon_s + 1, 2)`` float64 ``v, omega``, equal to :func:`controls_from_waypoints` of each plan.
    """
    waypoints = np.asarray(waypoints, dtype=np.float64)
    arrival_s = np.asarray(arrival_s, dtype=np.float64)
    kin = kinematics
    turn = _turns(waypoints[..., 2], kin.half_turn_sign)  # (P, legs)
    heading = waypoints[:, 1:, 2]
    step = np.diff(waypoints[..., :2], axis=1)
    drive = step[..., 0] * np.cos(heading) + step[..., 1] * np.sin(heading)
    t_rot, ta_rot, vp_rot = _trapezoid(np.abs(turn), kin.omega_radps, kin.alpha_radps2)
    t_drv, ta_drv, vp_drv = _trapezoid(np.abs(drive), kin.v_mps, kin.a_mps2)
    available = np.diff(arrival_s, axis=1)
    need = t_rot + t_drv
    safe = np.where(need > 0, need, 1.0)
    stretch = np.where(need > 0, np.minimum(available / safe, kin.max_stretch), 1.0)
    begin = arrival_s[:, 1:] - need * stretch  # (P, legs)
    boundaries = (
        np.asarray(start_s, dtype=np.float64)[:, None] - kin.lag_s - 0.5 + np.arange(horizon_s + 2, dtype=np.float64)
    )
    local = (boundaries[:, :, None] - begin[:, None, :]) / stretch[:, None, :]  # (P, samples, legs)

    def expand(a: np.ndarray) -> np.ndarray:
        return a[:, None, :]

    angle = np.sign(expand(turn)) * _progress(
        local, expand(np.abs(turn)), expand(t_rot), expand(ta_rot), expand(vp_rot), kin.alpha_radps2
    )
    dist = np.sign(expand(drive)) * _progress(
        local - expand(t_rot), expand(np.abs(drive)), expand(t_drv), expand(ta_drv), expand(vp_drv), kin.a_mps2
    )
    out = np.empty((waypoints.shape[0], horizon_s + 1, 2))
    out[..., 0] = np.diff(dist.sum(axis=2), axis=1)
    out[..., 1] = np.diff(angle.sum(axis=2), axis=1)
    return out
