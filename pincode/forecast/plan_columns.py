"""The plan context of a forecast request: two optional columns of its ``initial`` table.

A model that reads each robot's plan context (``[model] plan_context = true``,
:mod:`pincode.data.plan_context`) is told, per robot, how its known plan ends:

- ``plan_kind``: the ``kind`` of the known plan's last waypoint (``fetch``, ``carry``, ``queue``,
  ``dwell``, ``return``, ``park``, ``charge``; any other string reads as an unknown kind);
- ``plan_end_s``: when that waypoint is planned, in seconds from the forecast's start (negative: the
  robot reached it that long ago).

A robot whose two cells are empty, or a request without the columns, reads "nothing known of its
plan"; one with ``plan_end_s`` alone (a source whose plans have no kinds), a plan of unknown kind.
``pincode forecast --lake LAKE --at T`` fills them from the plans known at ``T``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pincode.core.errors import PincodeError
from pincode.data.plan_context import PLAN_CONTEXT_FEATURES, context_of, kind_codes, no_context

PLAN_COLUMNS = ("plan_kind", "plan_end_s")
"""The optional columns of ``initial`` that carry each robot's plan context."""


def request_plan_context(initial: pd.DataFrame, robot_ids: np.ndarray) -> np.ndarray | None:
    """``(R, PLAN_CONTEXT_FEATURES)`` float32 plan contexts of the ``initial`` rows (in their order), or
    None when ``initial`` has neither column.

    Raises:
        PincodeError: a robot with a ``plan_kind`` and no ``plan_end_s``, or a non-finite ``plan_end_s``,
            naming the robot.
    """
    present = [c for c in PLAN_COLUMNS if c in initial.columns]
    if not present:
        return None
    if len(present) == 1:
        raise PincodeError(
            f"initial poses: column {present[0]!r} needs {sorted(set(PLAN_COLUMNS) - set(present))[0]!r}"
        )
    kinds = initial["plan_kind"].to_numpy(object)
    has_kind = np.array([isinstance(k, str) and k != "" for k in kinds], dtype=bool)
    has_end = initial["plan_end_s"].notna().to_numpy(bool)  # a cell given, numeric or not
    ends = pd.to_numeric(initial["plan_end_s"], errors="coerce").to_numpy(np.float64)
    codes = kind_codes(np.where(has_kind, kinds, None), len(kinds))
    out = np.empty((len(robot_ids), PLAN_CONTEXT_FEATURES), dtype=np.float32)
    for i, robot in enumerate(str(r) for r in robot_ids):
        if not has_kind[i] and not has_end[i]:
            out[i] = no_context(())
            continue
        if not has_end[i]:
            raise PincodeError(f"initial poses: robot {robot!r} has a plan_kind ({kinds[i]!r}) but no plan_end_s")
        if not np.isfinite(ends[i]):
            raise PincodeError(f"initial poses: robot {robot!r} has plan_end_s {ends[i]:g}: a finite number of seconds")
        out[i] = context_of(int(codes[i]), float(ends[i]))
    return out
