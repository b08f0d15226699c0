"""Reference controls from plans, re-exported: the code lives in :mod:`pincode.data.plan_controls` (the data
layer reads plans into known-at-t0 references, so it may not import the forecast package)."""

from __future__ import annotations

from pincode.data.plan_controls import PlanKinematics, controls_from_waypoints, rest_to_rest_batch

__all__ = ["PlanKinematics", "controls_from_waypoints", "rest_to_rest_batch"]
