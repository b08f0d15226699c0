"""What the plans known at a forecast's start tell about each robot: the classes a deployable table splits by.

A live forecast (``--controls known``) reads each robot's known plan up to its last planned arrival; beyond
it the robot is assumed at rest. How much of the horizon that covers, and whether the robot is already
under way, sets how much any model can know. Every class is known at the start, so an operator can read
a forecast's expected error from it. At horizon ``h``:

- ``covers_under_way``: a known plan covers the whole ``h`` s and the newest record has the robot moving;
- ``covers_standing``: the plan covers ``h`` s, the robot stands at the start (``|v| <``
  :data:`STANDING_BELOW_MPS`): waiting at a turn, a queue slot or a reservation, about to follow it;
- ``ends``: a known plan ends within the ``h`` s (what the robot does after it, nobody announced);
- ``none``: no known plan ahead (parked, idle, or its next part not issued yet).
"""

from __future__ import annotations

import numpy as np

PLAN_SITUATIONS = ("covers_under_way", "covers_standing", "ends", "none")
"""The classes, in table order."""
STANDING_BELOW_MPS = 0.1
"""A robot whose newest record's ``|v|`` is below this [m/s] stands at the start."""


def plan_ahead_s(coverage: np.ndarray, horizon_s: float) -> np.ndarray:
    """``(n,)`` seconds of known plan ahead of the start from plan coverages ``(n,)`` of a ``horizon_s``
    read (``inf`` where the plan covers the whole read: at least ``horizon_s``)."""
    coverage = np.asarray(coverage, dtype=np.float64)
    return np.where(coverage >= 1.0, np.inf, coverage * float(horizon_s))


def plan_situations(ahead_s: np.ndarray, start_speed_mps: np.ndarray, horizon_s: float) -> np.ndarray:
    """``(n,)`` int8 index into :data:`PLAN_SITUATIONS` of each trajectory at ``horizon_s``.

    Args:
        ahead_s: ``(n,)`` seconds of known plan ahead of the start (:func:`plan_ahead_s`).
        start_speed_mps: ``(n,)`` the newest record's speed at the start [m/s] (its sign ignored).
        horizon_s: the horizon scored [s].
    """
    ahead = np.asarray(ahead_s, dtype=np.float64)
    standing = np.abs(np.asarray(start_speed_mps, dtype=np.float64)) < STANDING_BELOW_MPS
    covers = ahead >= float(horizon_s)
    out = np.full(ahead.shape, PLAN_SITUATIONS.index("none"), dtype=np.int8)
    out[(ahead > 0) & ~covers] = PLAN_SITUATIONS.index("ends")
    out[covers & standing] = PLAN_SITUATIONS.index("covers_standing")
    out[covers & ~standing] = PLAN_SITUATIONS.index("covers_under_way")
    return out


def split_by_situation(values: np.ndarray, situations: np.ndarray) -> dict[str, float | None]:
    """Mean of ``values`` ``(n,)`` (per-trajectory ADEs) over each class; None for an empty class."""
    values = np.asarray(values, dtype=np.float64)
    return {
        name: float(values[situations == k].mean()) if (situations == k).any() else None
        for k, name in enumerate(PLAN_SITUATIONS)
    }


def situation_counts(situations: np.ndarray) -> dict[str, int]:
    """Trajectories in each class."""
    return {name: int((situations == k).sum()) for k, name in enumerate(PLAN_SITUATIONS)}
