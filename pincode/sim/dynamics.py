"""True trajectories of one robot-day at the internal rate, vectorised over the whole day.

From the planned primitives (trapezoidal runs with a small lateral wobble, in-place rotations)
the *reference* pose is evaluated at every internal tick (10 Hz: ``n = 864000`` per day). The
drive follows the reference through a first-order actuator lag (time constant ``tau`` per robot,
``scipy.signal.lfilter``), which rounds off every start and stop. Because every straight run
ends with a settle pause before a rotation, lagging ``x``, ``y`` and the unwrapped heading alike
keeps the motion non-holonomic to within millimetres. The limits hold by construction: the
reference uses ``plan_margin`` of each limit and a first-order lag never increases the peak of a
rate or of its derivative.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.signal import lfilter

from pincode.sim.motion import progress
from pincode.sim.planner import PRIM_FIELDS

F = {name: i for i, name in enumerate(PRIM_FIELDS)}


@dataclasses.dataclass(frozen=True)
class TrueTrajectory:
    """One robot's true motion at the internal rate.

    ``x, y`` [m], ``theta`` [rad, unwrapped], each ``(n,)`` at times ``arange(n) * dt_s``.
    """

    dt_s: float
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray

    def velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """``(v, omega)`` ``(n - 1,)`` over each tick: forward speed [m/s] and yaw rate [rad/s]."""
        dx, dy = np.diff(self.x), np.diff(self.y)
        mid = 0.5 * (self.theta[1:] + self.theta[:-1])
        return (dx * np.cos(mid) + dy * np.sin(mid)) / self.dt_s, np.diff(self.theta) / self.dt_s


def reference_pose(prims: np.ndarray, home: tuple[float, float, float], n: int, dt_s: float):
    """Reference ``(x, y, theta)`` at ticks ``0..n-1`` from primitives ``(k, len(PRIM_FIELDS))``."""
    x = np.full(n, home[0])
    y = np.full(n, home[1])
    th = np.full(n, home[2])
    if len(prims) == 0:
        return x, y, th
    t0, T = prims[:, F["t0"]], prims[:, F["T"]]
    ux, uy, sth, D = prims[:, F["ux"]], prims[:, F["uy"]], prims[:, F["sth"]], prims[:, F["D"]]
    # pose held after each primitive
    xe = prims[:, F["x0"]] + ux * D
    ye = prims[:, F["y0"]] + uy * D
    the = prims[:, F["th0"]] + sth * D
    k0 = np.minimum(np.ceil(t0 / dt_s - 1e-9).astype(np.int64), n)
    counts = np.bincount(k0, minlength=n + 1)[:n]
    idx = np.cumsum(counts) - 1  # primitive in force at each tick (-1: none yet)
    has = idx >= 0
    x[has], y[has], th[has] = xe[idx[has]], ye[idx[has]], the[idx[has]]
    ticks = np.flatnonzero(has)
    p_of = idx[ticks]
    tau = ticks * dt_s - t0[p_of]
    moving = tau < T[p_of]
    ticks, p_of, tau = ticks[moving], p_of[moving], tau[moving]
    s = progress(tau, D[p_of], prims[p_of, F["vp"]], prims[p_of, F["acc"]], prims[p_of, F["ta"]], T[p_of])
    wob = prims[p_of, F["wob"]]
    run_d = np.where(D[p_of] > 0, D[p_of], 1.0)
    phase = np.pi * s / run_d
    lateral = wob * np.sin(phase) ** 2
    slope = np.arctan(wob * np.pi / run_d * np.sin(2.0 * phase))
    pux, puy = ux[p_of], uy[p_of]
    x[ticks] = prims[p_of, F["x0"]] + pux * s - puy * lateral
    y[ticks] = prims[p_of, F["y0"]] + puy * s + pux * lateral
    th[ticks] = prims[p_of, F["th0"]] + sth[p_of] * s + slope * (sth[p_of] == 0)
    return x, y, th


def true_trajectory(
    prims: np.ndarray, home: tuple[float, float, float], tau_s: float, n: int, dt_s: float
) -> TrueTrajectory:
    """The robot's true trajectory: the reference through a first-order lag of time constant ``tau_s``."""
    x, y, th = reference_pose(prims, home, n, dt_s)
    alpha = float(np.exp(-dt_s / tau_s))
    b, a = [1.0 - alpha], [1.0, -alpha]
    out = []
    for sig in (x, y, th):
        filtered, _ = lfilter(b, a, sig, zi=[alpha * sig[0]])
        out.append(filtered)
    return TrueTrajectory(dt_s, *out)
