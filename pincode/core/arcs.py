"""Unicycle arcs: a pose moved at constant ``(v, omega)`` for a given time, exactly.

The one integrator of constant rates that the causal series (:mod:`pincode.data.causal`) and the
live forecast start (:mod:`pincode.forecast.start`) share.
"""

from __future__ import annotations

import numpy as np

from pincode.core.angles import wrap_angle


def propagate(pose: np.ndarray, rates: np.ndarray, dt_s: np.ndarray) -> np.ndarray:
    """Poses after ``dt_s`` at constant rates (exact unicycle arcs).

    Args:
        pose: ``(R, 3)`` ``x, y, theta`` [m, m, rad].
        rates: ``(R, 2)`` ``v, omega`` [m/s, rad/s].
        dt_s: ``(R,)`` seconds to move (negative: back in time).

    Returns:
        ``(R, 3)`` poses, headings wrapped to ``(-pi, pi]``; a robot with ``dt_s == 0`` is unchanged.
    """
    pose = np.asarray(pose, dtype=np.float64)
    v, omega = np.asarray(rates, dtype=np.float64).T
    dt = np.asarray(dt_s, dtype=np.float64)
    theta = pose[:, 2]
    turn = omega * dt
    # sinc-like factors, stable as omega -> 0: the chord of the arc expressed at its mean heading
    half = 0.5 * turn
    chord = (
        v * dt * np.where(np.abs(half) > 1e-9, np.sin(half) / np.where(half == 0, 1.0, half), 1.0 - half * half / 6.0)
    )
    mid = theta + half
    out = np.stack(
        [pose[:, 0] + chord * np.cos(mid), pose[:, 1] + chord * np.sin(mid), wrap_angle(theta + turn)], axis=1
    )
    return np.where((dt == 0)[:, None], pose, out)
