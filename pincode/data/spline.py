"""Cubic-spline resampling of one robot's irregular records onto whole seconds (pure numpy/scipy).

The maths of the 1 Hz grid, apart from any storage: split a robot's records into contiguous
segments at gaps longer than ``max_gap_s``; through each segment fit one vectorised
:class:`scipy.interpolate.CubicSpline` (not-a-knot ends) of ``x, y, unwrap(theta)`` and, when the
source logged them, ``v, omega``; sample it at every whole second inside the segment (never
extrapolated, never across a gap); wrap the heading back to (-pi, pi]. When a segment lacks
logged controls they are derived from the pose splines: ``v = x' cos(theta) + y' sin(theta)``
(signed speed along the heading) and ``omega = theta'``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped to (-pi, pi] (``-pi`` maps to ``pi``)."""
    return np.pi - np.mod(np.pi - theta, 2.0 * np.pi)


def dedupe_sorted(t: np.ndarray) -> np.ndarray:
    """Boolean mask keeping the first of each run of equal values in sorted ``t``."""
    keep = np.ones(t.shape[0], dtype=bool)
    keep[1:] = t[1:] != t[:-1]
    return keep


def segment_bounds(t: np.ndarray, max_gap_s: float) -> np.ndarray:
    """``(n_segments, 2)`` index ranges ``[i0, i1)`` of ``t`` (seconds, strictly increasing)
    between which no two consecutive records are more than ``max_gap_s`` apart."""
    if t.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    breaks = np.flatnonzero(np.diff(t) > max_gap_s) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [t.shape[0]]])
    return np.stack([starts, ends], axis=1).astype(np.int64)


@dataclass(frozen=True)
class Resampled:
    """One segment on the 1 Hz grid.

    Attributes:
        t: ``(n,)`` int64 whole seconds (same epoch as the input times).
        series: ``(n, 5)`` float64 ``x, y, theta, v, omega`` [m, m, rad, m/s, rad/s], theta wrapped.
        derived_controls: True when ``v, omega`` come from the pose splines.
    """

    t: np.ndarray
    series: np.ndarray
    derived_controls: bool


def resample_segment(t: np.ndarray, pose: np.ndarray, controls: np.ndarray | None,
                     lo: int | None = None, hi: int | None = None) -> Resampled:
    """Sample one contiguous segment at every whole second in ``[ceil(t[0]), floor(t[-1])]``.

    Args:
        t: ``(m,)`` float64 record times [s], strictly increasing, ``m >= 2``.
        pose: ``(m, 3)`` float64 ``x, y, theta`` [m, m, rad]; theta in any range (it is unwrapped).
        controls: ``(m, 2)`` float64 logged ``v, omega`` [m/s, rad/s], or None to derive them.
        lo, hi: optional whole-second bounds: only grid seconds ``lo <= s < hi`` are returned.

    Returns:
        :class:`Resampled` (possibly with zero samples when no whole second falls inside).
    """
    if t.shape[0] < 2:
        raise ValueError(f"a segment needs at least 2 records to spline, got {t.shape[0]}")
    first, last = int(np.ceil(t[0])), int(np.floor(t[-1]))
    if lo is not None:
        first = max(first, lo)
    if hi is not None:
        last = min(last, hi - 1)
    grid = np.arange(first, last + 1, dtype=np.int64)
    if grid.shape[0] == 0:
        return Resampled(grid, np.zeros((0, 5)), controls is None)
    values = np.column_stack([pose[:, 0], pose[:, 1], np.unwrap(pose[:, 2])])
    if controls is not None:
        values = np.column_stack([values, controls])
    spline = CubicSpline(t, values, axis=0, bc_type="not-a-knot", extrapolate=False)
    g = grid.astype(np.float64)
    at = spline(g)
    if controls is not None:
        v, omega = at[:, 3], at[:, 4]
    else:
        rate = spline(g, 1)
        v = rate[:, 0] * np.cos(at[:, 2]) + rate[:, 1] * np.sin(at[:, 2])
        omega = rate[:, 2]
    series = np.column_stack([at[:, 0], at[:, 1], wrap_angle(at[:, 2]), v, omega])
    return Resampled(grid, series, controls is None)
