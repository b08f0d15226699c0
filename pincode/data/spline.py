"""Cubic-spline resampling of one robot's irregular records onto whole seconds (pure numpy/scipy).

The maths of the 1 Hz grid, apart from any storage:

1. clean: drop exact and near-duplicate times (closer than ``min_dt_s``) and position *spikes*
   (a record that implies more than ``max_speed_mps`` with both neighbours while those two agree);
2. split into contiguous segments at gaps longer than ``max_gap_s`` and at persistent jumps
   (a step faster than ``max_speed_mps`` that is not a spike);
3. through each segment fit one vectorised :class:`scipy.interpolate.CubicSpline` (not-a-knot
   ends) of ``x, y, unwrap(theta)``, sample it at every whole second inside the segment (never
   extrapolated, never across a gap) and wrap the heading back to (-pi, pi];
4. controls: where the source logged ``v, omega`` (finite, in runs of records no further apart
   than ``max_gap_s``) they are splined the same way; every other sample derives them from the
   pose spline, ``v = x' cos(theta) + y' sin(theta)`` (signed speed along the heading) and
   ``omega = theta'``, and is flagged as derived.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from pincode.core.angles import wrap_angle


def dedupe_sorted(t: np.ndarray, min_dt: float = 0.0) -> np.ndarray:
    """Boolean mask over sorted ``t`` keeping a record unless it is within ``min_dt`` of (or
    equal to) the previous record."""
    keep = np.ones(t.shape[0], dtype=bool)
    if min_dt > 0:
        keep[1:] = np.diff(t) >= min_dt
    else:
        keep[1:] = t[1:] != t[:-1]
    return keep


def step_speed(t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """``(m - 1,)`` speed [m/s] implied between consecutive records (``t`` strictly increasing)."""
    return np.hypot(*np.diff(xy, axis=0).T) / np.diff(t)


def spikes(t: np.ndarray, xy: np.ndarray, max_speed: float) -> np.ndarray:
    """Boolean mask of position spikes: interior records whose steps to both neighbours exceed
    ``max_speed`` while the neighbours themselves are within it of each other."""
    out = np.zeros(t.shape[0], dtype=bool)
    if t.shape[0] < 3:
        return out
    fast = step_speed(t, xy) > max_speed
    bridge = np.hypot(*(xy[2:] - xy[:-2]).T) / (t[2:] - t[:-2]) <= max_speed
    out[1:-1] = fast[:-1] & fast[1:] & bridge
    return out


def segment_bounds(t: np.ndarray, max_gap_s: float, breaks: np.ndarray | None = None) -> np.ndarray:
    """``(n_segments, 2)`` index ranges ``[i0, i1)`` of ``t`` (seconds, strictly increasing)
    between which no two consecutive records are more than ``max_gap_s`` apart.

    ``breaks`` (optional, ``(m - 1,)`` bool) forces a split between records ``i`` and ``i + 1``.
    """
    if t.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    cut = np.diff(t) > max_gap_s
    if breaks is not None:
        cut |= breaks
    starts = np.concatenate([[0], np.flatnonzero(cut) + 1])
    ends = np.concatenate([starts[1:], [t.shape[0]]])
    return np.stack([starts, ends], axis=1).astype(np.int64)


@dataclass(frozen=True)
class Resampled:
    """One segment on the 1 Hz grid.

    Attributes:
        t: ``(n,)`` int64 whole seconds (same epoch as the input times).
        series: ``(n, 5)`` float64 ``x, y, theta, v, omega`` [m, m, rad, m/s, rad/s], theta wrapped.
        derived: ``(n,)`` bool, True where ``v, omega`` come from the pose spline.
    """

    t: np.ndarray
    series: np.ndarray
    derived: np.ndarray


def resample_segment(
    t: np.ndarray,
    pose: np.ndarray,
    controls: np.ndarray | None,
    lo: int | None = None,
    hi: int | None = None,
    max_gap_s: float = 5.0,
) -> Resampled:
    """Sample one contiguous segment at every whole second in ``[ceil(t[0]), floor(t[-1])]``.

    Args:
        t: ``(m,)`` float64 record times [s], strictly increasing, ``m >= 2``.
        pose: ``(m, 3)`` float64 ``x, y, theta`` [m, m, rad]; theta in any range (it is unwrapped).
        controls: ``(m, 2)`` float64 logged ``v, omega`` [m/s, rad/s] with NaN where absent, or
            None when the source has none.
        lo, hi: optional whole-second bounds: only grid seconds ``lo <= s < hi`` are returned.
        max_gap_s: a run of logged controls is not bridged across a longer gap.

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
        return Resampled(grid, np.zeros((0, 5)), np.zeros(0, dtype=bool))
    g = grid.astype(np.float64)
    spline = CubicSpline(
        t,
        np.column_stack([pose[:, 0], pose[:, 1], np.unwrap(pose[:, 2])]),
        axis=0,
        bc_type="not-a-knot",
        extrapolate=False,
    )
    at, rate = spline(g), spline(g, 1)
    v = rate[:, 0] * np.cos(at[:, 2]) + rate[:, 1] * np.sin(at[:, 2])
    omega = rate[:, 2]
    derived = np.ones(grid.shape[0], dtype=bool)
    if controls is not None:
        has = np.isfinite(controls).all(axis=1)
        tc, cc = t[has], controls[has]
        for i0, i1 in segment_bounds(tc, max_gap_s):
            if i1 - i0 < 2:
                continue
            inside = (g >= tc[i0]) & (g <= tc[i1 - 1])
            if not inside.any():
                continue
            logged = CubicSpline(tc[i0:i1], cc[i0:i1], axis=0, bc_type="not-a-knot")(g[inside])
            v[inside], omega[inside] = logged[:, 0], logged[:, 1]
            derived[inside] = False
    series = np.column_stack([at[:, 0], at[:, 1], wrap_angle(at[:, 2]), v, omega])
    return Resampled(grid, series, derived)
