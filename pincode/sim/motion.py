"""Trapezoidal motion profiles: timing for the planner and vectorised evaluation for dynamics.

A move of length ``D`` (metres, or radians for a rotation) from rest to rest under a cruise
limit ``v`` and an acceleration limit ``a`` accelerates for ``ta``, cruises at ``vp`` and
decelerates for ``ta``; when ``D < v**2 / a`` it is triangular with peak ``vp = sqrt(a D)``.
"""

from __future__ import annotations

import math

import numpy as np


def trapezoid(distance: float, v: float, a: float) -> tuple[float, float, float]:
    """``(T, ta, vp)``: duration [s], acceleration time [s] and peak rate of a rest-to-rest move."""
    if distance <= 0:
        return 0.0, 0.0, 0.0
    if distance >= v * v / a:
        return distance / v + v / a, v / a, v
    vp = math.sqrt(a * distance)
    return 2.0 * vp / a, vp / a, vp


def passage_times(n: int, step: float, v: float, a: float) -> list[float]:
    """Times [s] at which a move of ``n`` steps of ``step`` reaches ``0, step, ..., n step`` (n + 1 values)."""
    distance = n * step
    total, ta, vp = trapezoid(distance, v, a)
    ramp = 0.5 * a * ta * ta
    out = [0.0]
    sqrt = math.sqrt
    for k in range(1, n):
        s = k * step
        if s <= ramp:
            out.append(sqrt(2.0 * s / a))
        elif s <= distance - ramp:
            out.append(ta + (s - ramp) / vp)
        else:
            out.append(total - sqrt(2.0 * max(distance - s, 0.0) / a))
    out.append(total)
    return out


def progress(
    tau: np.ndarray, distance: np.ndarray, vp: np.ndarray, a: np.ndarray, ta: np.ndarray, total: np.ndarray
) -> np.ndarray:
    """Distance covered at local times ``tau`` (all arrays broadcast; ``tau`` clipped to ``[0, T]``)."""
    tau = np.clip(tau, 0.0, total)
    ramp = 0.5 * a * ta * ta
    return np.where(
        tau < ta,
        0.5 * a * tau * tau,
        np.where(tau < total - ta, ramp + vp * (tau - ta), distance - 0.5 * a * (total - tau) ** 2),
    )
