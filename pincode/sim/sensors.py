"""What the fleet's export records: odometry, localisation and the logging artefacts.

For each robot-day, records are taken at about 1 Hz: ``t_k = k + phase + jitter_k`` seconds
(per-robot phase, jitter clipped at +-0.45 s so records stay ordered), then

- ``v, omega``: odometry, the mean velocity over the last ``odo_window_s`` (0.3 s). Wheel slip makes the wheels turn
  faster than the body moves (more
  under hard acceleration, on slippery floor cells, and in in-place rotation); a per-robot scale
  bias, a constant gyro bias and white noise while moving are added.
- ``x, y, theta``: localisation. White noise plus occasional *jumps*: a wrong fix of
  ``jump_sd_m`` held for 2-15 s.
- artefacts: dropped records, multi-second outages, duplicated records and rare corrupt rows
  (NaN, or physically impossible values) that ingest must reject.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pincode.sim.config import SimConfig
from pincode.sim.dynamics import TrueTrajectory
from pincode.sim.layout import Layout

DAY_S = 86400


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Fixed traits of one robot (the same every day)."""

    phase_s: float
    """Logging phase within each second [s]."""
    lag_s: float
    """Actuator time constant [s]."""
    v_scale: float
    """Odometry speed scale (1 + bias)."""
    omega_scale: float
    """Odometry yaw-rate scale (1 + bias)."""
    gyro_bias: float
    """Constant yaw-rate bias [rad/s]."""
    slip_rotation: float
    """Wheel slip while rotating in place (fraction)."""


def robot_params(config: SimConfig, robot: int) -> RobotParams:
    """The traits of robot ``robot`` for ``config.seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 3, robot]))
    return RobotParams(
        phase_s=float(rng.uniform(0.0, 1.0)),
        lag_s=float(rng.uniform(*config.lag_s)),
        v_scale=1.0 + float(np.clip(rng.normal(0.0, config.odo_scale_sd), -0.1, 0.1)),
        omega_scale=1.0 + float(np.clip(rng.normal(0.0, config.odo_scale_sd), -0.1, 0.1)),
        gyro_bias=float(rng.normal(0.0, config.gyro_bias_sd)),
        slip_rotation=float(config.slip_rotation * rng.uniform(0.5, 1.5)),
    )


def slippery_cells(config: SimConfig, layout: Layout) -> np.ndarray:
    """(cells,) bool: floor cells where wheels slip more (fixed for a seed)."""
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 2]))
    return rng.uniform(size=layout.n_cells) < config.slip_patch_frac


def record_robot_day(
    traj: TrueTrajectory,
    params: RobotParams,
    config: SimConfig,
    layout: Layout,
    slippery: np.ndarray,
    rng: np.random.Generator,
) -> dict[str, np.ndarray]:
    """The exported records of one robot-day: ``t_s`` (seconds after midnight) and ``x, y, theta, v, omega``."""
    dt = traj.dt_s
    n = traj.x.shape[0]
    k = np.arange(DAY_S, dtype=np.float64)
    t = k + params.phase_s + np.clip(rng.normal(0.0, config.jitter_sd_s, DAY_S), -0.45, 0.45)
    keep = (t >= 0.0) & (t < (n - 2) * dt) & (rng.uniform(size=DAY_S) >= config.drop_prob)
    for _ in range(rng.poisson(config.outages_per_day)):
        start = rng.uniform(0.0, DAY_S)
        keep &= ~((t >= start) & (t < start + rng.uniform(5.0, 180.0)))
    t = t[keep]
    pos = t / dt
    i = np.maximum(pos.astype(np.int64), 1)
    f = pos - i
    x = traj.x[i] + f * (traj.x[i + 1] - traj.x[i])
    y = traj.y[i] + f * (traj.y[i + 1] - traj.y[i])
    th = traj.theta[i] + f * (traj.theta[i + 1] - traj.theta[i])

    def forward(j: np.ndarray, back: int) -> np.ndarray:
        """Mean forward speed over ticks ``j - back .. j``."""
        lo = np.maximum(j - back, 0)
        mid = 0.5 * (traj.theta[j] + traj.theta[lo])
        return ((traj.x[j] - traj.x[lo]) * np.cos(mid) + (traj.y[j] - traj.y[lo]) * np.sin(mid)) / (back * dt)

    win = max(1, int(round(config.odo_window_s / dt)))
    j = i + 1
    v_true = forward(j, win)  # what the drive's estimator reports
    acc = (forward(j, 1) - forward(j - 1, 1)) / dt
    w_true = (traj.theta[j] - traj.theta[np.maximum(j - win, 0)]) / (win * dt)
    moving = (np.abs(v_true) > 5e-3) | (np.abs(w_true) > 5e-3)
    cell = layout.cell_of(x, y)
    patch = slippery[np.maximum(cell, 0)] & (cell >= 0) & moving
    slip_v = config.slip_accel * np.minimum(np.abs(acc) / config.a_max, 1.0) + config.slip_patch * patch
    rotating = (np.abs(w_true) > 0.05) & (np.abs(v_true) < 0.05)
    slip_w = params.slip_rotation * rotating + config.slip_patch * patch
    m = len(t)
    v = params.v_scale * v_true / (1.0 - slip_v) + rng.normal(0.0, config.v_noise_sd, m) * moving
    w = (
        params.omega_scale * w_true / (1.0 - slip_w)
        + params.gyro_bias
        + rng.normal(0.0, config.omega_noise_sd, m) * moving
    )

    jx = np.zeros(m)
    jy = np.zeros(m)
    jt = np.zeros(m)
    for _ in range(rng.poisson(config.jumps_per_h * 24.0)):
        start = rng.uniform(0.0, DAY_S)
        sel = (t >= start) & (t < start + rng.uniform(2.0, 15.0))
        jx[sel] += rng.normal(0.0, config.jump_sd_m)
        jy[sel] += rng.normal(0.0, config.jump_sd_m)
        jt[sel] += rng.normal(0.0, 0.02)
    x = x + rng.normal(0.0, config.pos_noise_sd, m) + jx
    y = y + rng.normal(0.0, config.pos_noise_sd, m) + jy
    th = th + rng.normal(0.0, config.theta_noise_sd, m) + jt
    th = np.pi - np.mod(np.pi - th, 2.0 * np.pi)  # wrap to (-pi, pi]

    rec = {"t_s": t, "x": x, "y": y, "theta": th, "v": v, "omega": w}
    dup = rng.uniform(size=m) < config.duplicate_prob
    if dup.any():
        reps = 1 + dup.astype(np.int64)
        rec = {key: np.repeat(val, reps) for key, val in rec.items()}
        m = len(rec["t_s"])
    bad = np.flatnonzero(rng.uniform(size=m) < config.corrupt_prob)
    if len(bad):
        how = rng.integers(0, 6, len(bad))
        for code, (col, value) in enumerate(
            (("x", np.nan), ("y", np.nan), ("theta", np.nan), ("v", np.nan), ("x", 1.0e6), ("v", 42.0))
        ):
            rec[col][bad[how == code]] = value
    return rec
