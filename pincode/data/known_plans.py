"""Reference controls known at a forecast's start: from the plan waypoints issued at or before t0.

For a window starting at ``t0`` and one robot, the plan *known at t0* is every waypoint whose
plan part was issued at or before ``t0`` (``issued_s <= t0``), less the waypoints a newer part
issued before their arrival superseded (a re-plan: waypoint ``w`` is dropped when some part was
issued in ``(issued_w, min(planned_w, t0)]``). Its waypoints and planned arrival times become
``(v, omega)`` at 1 Hz through :func:`pincode.data.plan_controls.controls_from_waypoints`, read rest to
rest (:class:`~pincode.data.plan_controls.PlanKinematics`): the robot follows its known plan and, after
its last known waypoint, stands still. When no known waypoint lies at or before ``t0`` (the first
plan of the day) the robot's start pose at ``t0`` is the leg's origin.

``coverage`` is the share of the horizon that a known plan covers: ``clip((last known planned
arrival - t0) / H, 0, 1)``; 0 for a robot with no known plan ahead (parked, idle, or its next part
not issued yet). :meth:`KnownPlans.context` reads the kind and time of the known plan's last waypoint
(:mod:`pincode.data.plan_context`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from pincode.data.plan_context import PLAN_CONTEXT_FEATURES, context_of, kind_codes, no_context
from pincode.data.plan_controls import PlanKinematics, controls_from_waypoints, rest_to_rest_batch

PLANS_FILE = "plans.parquet"
"""File name of a dataset's plan waypoints (``robot_id, x, y, theta, planned_s, issued_s``, optional ``kind``)."""
LOOKBACK_S = 6 * 3600.0
"""How far before ``t0`` a known waypoint is looked for [s] (the robot's reference position)."""


@dataclass(frozen=True)
class RobotPlan:
    """One robot's waypoints, sorted by planned arrival.

    Attributes:
        pose: ``(K, 3)`` float64 ``x, y, theta`` [m, m, rad].
        planned_s: ``(K,)`` float64 planned arrivals [s since the epoch].
        issued_s: ``(K,)`` float64 issue instants of their plan parts [s since the epoch].
        superseded_at: ``(K,)`` float64 the first issue instant after ``issued_s`` and before the
            planned arrival (a newer part that replaces the waypoint), ``inf`` when none.
        kind: ``(K,)`` int8 waypoint kinds (:func:`~pincode.data.plan_context.kind_codes`; all unknown
            without a ``kind`` column).
    """

    pose: np.ndarray
    planned_s: np.ndarray
    issued_s: np.ndarray
    superseded_at: np.ndarray
    kind: np.ndarray


class KnownPlans:
    """Every robot's plan, queried for what was known at an instant."""

    def __init__(self, frame: pd.DataFrame) -> None:
        """``frame``: ``robot_id, x, y, theta, planned_s, issued_s`` and optionally ``kind`` (any order)."""
        self.by_robot: dict[str, RobotPlan] = {}
        if frame.empty:
            return
        frame = frame.sort_values(["robot_id", "planned_s", "issued_s"], kind="stable")
        for robot, g in frame.groupby("robot_id", sort=False):
            issued = g["issued_s"].to_numpy(np.float64)
            planned = g["planned_s"].to_numpy(np.float64)
            issues = np.unique(issued)
            nxt_idx = np.searchsorted(issues, issued, side="right")
            nxt = np.where(nxt_idx < issues.shape[0], issues[np.minimum(nxt_idx, issues.shape[0] - 1)], np.inf)
            superseded = np.where(nxt < planned, nxt, np.inf)
            kinds = kind_codes(g["kind"].to_numpy(object) if "kind" in g else None, len(g))
            self.by_robot[str(robot)] = RobotPlan(
                g[["x", "y", "theta"]].to_numpy(np.float64), planned, issued, superseded, kinds
            )

    @classmethod
    def read(cls, path) -> "KnownPlans":
        """From a dataset's ``plans.parquet``."""
        return cls(pd.read_parquet(path))

    def __bool__(self) -> bool:
        return bool(self.by_robot)

    def _legs(
        self, robot_id: str, t0: float, horizon_s: int, start_pose: np.ndarray | None, anchor: bool = False
    ) -> tuple[np.ndarray, np.ndarray, float] | None:
        """The known waypoints and arrivals of one robot from ``t0`` (``(K, 3)``, ``(K,)``, ``K >= 2``) and its
        plan coverage, or None when no known plan lies ahead (the robot stands still). ``anchor``: the leg in
        progress starts from ``start_pose`` at ``t0`` instead of its planned origin
        (:attr:`~pincode.data.plan_controls.PlanKinematics.anchor_below_mps`)."""
        plan = self.by_robot.get(str(robot_id))
        if plan is None:
            return None
        lo = int(np.searchsorted(plan.planned_s, t0 - LOOKBACK_S, side="left"))
        hi = int(np.searchsorted(plan.planned_s, t0 + horizon_s + 1.0, side="right")) + 8
        sl = slice(lo, min(hi, plan.planned_s.shape[0]))
        issued, planned = plan.issued_s[sl], plan.planned_s[sl]
        known = (issued <= t0) & ~(plan.superseded_at[sl] <= t0)
        if not known.any():
            return None
        pose, planned = plan.pose[sl][known], planned[known]
        ahead = planned > t0
        if not ahead.any():
            return None
        first_ahead = int(np.argmax(ahead))
        last = int(np.searchsorted(planned, t0 + horizon_s + 1.0, side="right"))
        last = min(last + 1, planned.shape[0])
        if first_ahead > 0:
            wp, times = pose[first_ahead - 1 : last], planned[first_ahead - 1 : last]
        elif start_pose is not None and np.isfinite(start_pose).all():
            wp = np.vstack([np.asarray(start_pose, dtype=np.float64)[None], pose[:last]])
            times = np.r_[min(t0, issued[known][0]), planned[:last]]
        else:
            wp, times = pose[:last], planned[:last]
        if anchor and times[0] < t0 and start_pose is not None and np.isfinite(start_pose).all():
            wp = np.vstack([np.asarray(start_pose, dtype=np.float64)[None], wp[1:]])
            times = np.r_[t0, times[1:]]
        keep = np.r_[np.diff(times) > 0, True]  # equal planned instants: the later waypoint wins
        wp, times = wp[keep], times[keep]
        coverage = float(np.clip((planned[-1] - t0) / max(horizon_s, 1), 0.0, 1.0))
        if times.shape[0] < 2:
            return np.zeros((0, 3)), np.zeros(0), coverage
        return wp, times, coverage

    def robot(
        self,
        robot_id: str,
        t0: float,
        horizon_s: int,
        start_pose: np.ndarray | None = None,
        kinematics: PlanKinematics | None = None,
        start_speed: float | None = None,
    ) -> tuple[np.ndarray, float]:
        """``(H + 1, 2)`` known reference ``v, omega`` of one robot from ``t0``, and its plan coverage.

        Args:
            robot_id: the robot.
            t0: the forecast start [s since the epoch].
            horizon_s: seconds forecast (``H``).
            start_pose: ``(3,)`` the robot's (causal) pose at ``t0``: the origin of the first known leg
                when no known waypoint lies at or before ``t0``; None: that leg is dropped.
            kinematics: limits of the rest-to-rest reading (default :class:`PlanKinematics`).
            start_speed: the newest record's speed ``v`` [m/s] at ``t0``, or None (the leg in progress is never
                re-anchored; :attr:`PlanKinematics.anchor_below_mps`).
        """
        kinematics = kinematics or PlanKinematics()
        legs = self._legs(robot_id, t0, horizon_s, start_pose, _anchors(kinematics, start_speed))
        if legs is None:
            return np.zeros((horizon_s + 1, 2)), 0.0
        wp, times, coverage = legs
        if times.shape[0] < 2:
            return np.zeros((horizon_s + 1, 2)), coverage
        return controls_from_waypoints(wp, times, t0, horizon_s, kinematics), coverage

    def references(
        self,
        robot_ids: np.ndarray,
        start_s: np.ndarray,
        horizon_s: int,
        start_pose: np.ndarray | None = None,
        kinematics: PlanKinematics | None = None,
        start_speed: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Known references of a batch of windows.

        Args:
            robot_ids: ``(B, N)`` robot ids in slot order.
            start_s: ``(B,)`` window starts [s since the epoch].
            horizon_s: seconds forecast (``H``).
            start_pose: ``(B, N, 3)`` causal start poses, or None.
            kinematics: as :meth:`robot`.
            start_speed: ``(B, N)`` the newest records' speeds ``v`` at the starts [m/s], or None; as :meth:`robot`.

        Returns:
            ``(B, N, H + 1, 2)`` float32 ``v, omega`` and ``(B, N)`` float32 plan coverage in ``[0, 1]``.
        """
        kinematics = kinematics or PlanKinematics()
        b, n = robot_ids.shape
        controls = np.zeros((b, n, horizon_s + 1, 2), dtype=np.float32)
        coverage = np.zeros((b, n), dtype=np.float32)
        slots, plans = [], []
        for i in range(b):
            for j in range(n):
                pose = None if start_pose is None else start_pose[i, j]
                speed = None if start_speed is None else float(start_speed[i, j])
                legs = self._legs(str(robot_ids[i, j]), float(start_s[i]), horizon_s, pose, _anchors(kinematics, speed))
                if legs is None:
                    continue
                coverage[i, j] = legs[2]
                if legs[1].shape[0] >= 2:
                    slots.append((i, j))
                    plans.append(legs)
        if not plans:
            return controls, coverage
        # one padded batch through the rest-to-rest reading: a padded leg repeats the last waypoint
        k = max(p[1].shape[0] for p in plans)
        wp = np.empty((len(plans), k, 3))
        times = np.empty((len(plans), k))
        for p, (w, t, _) in enumerate(plans):
            wp[p, : t.shape[0]], wp[p, t.shape[0] :] = w, w[-1]
            times[p, : t.shape[0]], times[p, t.shape[0] :] = t, t[-1]
        rows, cols = np.array(slots).T
        refs = rest_to_rest_batch(wp, times, start_s[rows].astype(np.float64), horizon_s, kinematics)
        controls[rows, cols] = refs.astype(np.float32)
        return controls, coverage

    def plan_end(self, robot_id: str, t0: float) -> tuple[int, float] | None:
        """The known plan's last waypoint of one robot at ``t0``, among those planned from ``t0 - LOOKBACK_S``
        on: its kind code (:func:`~pincode.data.plan_context.kind_codes`) and its planned arrival minus ``t0``
        [s] (negative: before the start); None when no waypoint is known."""
        plan = self.by_robot.get(str(robot_id))
        if plan is None:
            return None
        lo = int(np.searchsorted(plan.planned_s, t0 - LOOKBACK_S, side="left"))
        known = (plan.issued_s[lo:] <= t0) & ~(plan.superseded_at[lo:] <= t0)
        if not known.any():
            return None
        last = lo + int(np.flatnonzero(known)[-1])  # sorted by planned arrival: the known plan's end
        return int(plan.kind[last]), float(plan.planned_s[last] - t0)

    def robot_context(self, robot_id: str, t0: float) -> np.ndarray:
        """``(PLAN_CONTEXT_FEATURES,)`` float32 plan context of one robot at ``t0``
        (:mod:`pincode.data.plan_context`) from its :meth:`plan_end`; :func:`no_context` when none is known."""
        end = self.plan_end(robot_id, t0)
        return no_context(()) if end is None else context_of(*end)

    def context(self, robot_ids: np.ndarray, start_s: np.ndarray) -> np.ndarray:
        """``(B, N, PLAN_CONTEXT_FEATURES)`` float32 plan contexts of ``robot_ids (B, N)`` at the window
        starts ``start_s (B,)`` [s since the epoch] (:meth:`robot_context`)."""
        b, n = robot_ids.shape
        out = np.empty((b, n, PLAN_CONTEXT_FEATURES), dtype=np.float32)
        for i in range(b):
            for j in range(n):
                out[i, j] = self.robot_context(str(robot_ids[i, j]), float(start_s[i]))
        return out


def _anchors(kinematics: PlanKinematics, start_speed: float | None) -> bool:
    """True when the leg in progress is read from the robot's own pose: its newest record's speed is known,
    finite and below ``kinematics.anchor_below_mps``."""
    return start_speed is not None and bool(np.isfinite(start_speed)) and abs(start_speed) < kinematics.anchor_below_mps
