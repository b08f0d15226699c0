"""The simulator's ground truth at the 1 Hz grid: true poses and noise-free controls of one day.

What the logged odometry would be with perfect sensors: at each whole second ``s`` of the day the
true forward speed ``v`` and yaw rate ``omega`` (central differences over the neighbouring internal
ticks of the :class:`~pincode.sim.dynamics.TrueTrajectory`) beside the true pose. It feeds the
evaluation-only diagnostic ``unicycle_true_controls`` (never a model input): the unicycle on these
controls shows how much of the unicycle's error is noise in the logged odometry and how much is
dynamics (1 Hz sampling of accelerations and turns) or localisation noise in the logged poses.

A day is independent of every other one (the fleet is parked at midnight), so any day index can be
recomputed from the config alone; it costs about as much as simulating the day (0.3 s a robot).
"""

from __future__ import annotations

import numpy as np

from pincode.core.angles import wrap_angle
from pincode.sim.config import SimConfig

DAY_S = 86400
TRUTH_CHANNELS = ("x", "y", "theta", "v", "omega")
"""The channels of :func:`true_day_1hz`'s array, in order [m, m, rad, m/s, rad/s]."""


def true_day_1hz(config: SimConfig, day_index: int, robots: list[int] | None = None) -> np.ndarray:
    """The true state of every robot at each whole second of day ``day_index``.

    Args:
        config: the simulator config that wrote the logs (the ``[simulate]`` table).
        day_index: 0-based day after ``config.start`` (any index >= 0: the day is recomputed).
        robots: robot indices to compute (default: all ``config.robots``).

    Returns:
        ``(len(robots), 86400, 5)`` float64: ``x, y, theta, v, omega`` (:data:`TRUTH_CHANNELS`) at
        ``t = 0 .. 86399`` s after midnight UTC; ``theta`` wrapped to ``(-pi, pi]``.

    Raises:
        ValueError: a negative day index or a robot index outside the fleet.
    """
    from pincode.sim.fleet import simulate_day_plan
    from pincode.sim.run import trajectory_of, world

    if day_index < 0:
        raise ValueError(f"day_index must be >= 0, got {day_index}")
    chosen = list(range(config.robots)) if robots is None else [int(r) for r in robots]
    bad = [r for r in chosen if not 0 <= r < config.robots]
    if bad:
        raise ValueError(f"robot indices {bad[:5]} are outside the fleet of {config.robots}")
    layout, router = world(config)
    plan = simulate_day_plan(config, layout, router, day_index)
    out = np.empty((len(chosen), DAY_S, len(TRUTH_CHANNELS)))
    for i, robot in enumerate(chosen):
        traj = trajectory_of(config, layout, plan, robot)
        k = np.round(np.arange(DAY_S) * config.internal_hz).astype(np.int64)  # the tick at each whole second
        lo, hi = np.maximum(k - 1, 0), k + 1
        span_s = (hi - lo) * traj.dt_s
        mid = 0.5 * (traj.theta[hi] + traj.theta[lo])
        dx, dy = traj.x[hi] - traj.x[lo], traj.y[hi] - traj.y[lo]
        out[i, :, 0] = traj.x[k]
        out[i, :, 1] = traj.y[k]
        out[i, :, 2] = wrap_angle(traj.theta[k])
        out[i, :, 3] = (dx * np.cos(mid) + dy * np.sin(mid)) / span_s
        out[i, :, 4] = (traj.theta[hi] - traj.theta[lo]) / span_s
    return out
