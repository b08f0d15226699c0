"""The plan context: the kind and time of each robot's known plan end, from the parts issued by the start only."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pincode.data.known_plans import KnownPlans
from pincode.data.plan_context import END_CLIP, END_SCALE_S, PLAN_CONTEXT_FEATURES, PLAN_KINDS, kind_codes, no_context

T0 = 1_000_000.0
KIND_UNKNOWN, KNOWN, END_IN = len(PLAN_KINDS), len(PLAN_KINDS) + 1, len(PLAN_KINDS) + 2


def _plans(rows: list[tuple[str, float, float, str | None]], with_kind: bool = True) -> pd.DataFrame:
    """Waypoints ``(robot, planned_s, issued_s, kind)`` at made-up places."""
    frame = pd.DataFrame(
        {
            "robot_id": [r[0] for r in rows],
            "x": np.arange(len(rows), dtype=float),
            "y": 0.0,
            "theta": 0.0,
            "planned_s": [r[1] for r in rows],
            "issued_s": [r[2] for r in rows],
        }
    )
    if with_kind:
        frame["kind"] = [r[3] for r in rows]
    return frame


def _kind(context: np.ndarray) -> str | None:
    hot = np.flatnonzero(context[: len(PLAN_KINDS)])
    return PLAN_KINDS[int(hot[0])] if hot.size else None


def test_the_context_names_the_kind_and_time_of_the_known_plans_last_waypoint():
    plans = KnownPlans(
        _plans([("R0", T0 - 30, T0 - 60, "return"), ("R0", T0 + 20, T0 - 5, "fetch"), ("R0", T0 + 90, T0 + 1, "carry")])
    )
    context = plans.robot_context("R0", T0)
    assert context.shape == (PLAN_CONTEXT_FEATURES,)
    # the carry part issued one second after the start does not reach it: the known plan ends at the fetch
    assert _kind(context) == "fetch"
    assert context[END_IN] == pytest.approx(20 / END_SCALE_S)
    assert context[KNOWN] == 1.0 and context[KIND_UNKNOWN] == 0.0
    # one second later the carry is known and ends the plan
    later = plans.robot_context("R0", T0 + 1)
    assert _kind(later) == "carry" and later[END_IN] == pytest.approx(89 / END_SCALE_S)


def test_a_plan_ended_before_the_start_reads_as_a_negative_time_clipped_at_the_bound():
    plans = KnownPlans(_plans([("R0", T0 - 30, T0 - 60, "park"), ("R1", T0 - 3600, T0 - 3700, "charge")]))
    parked = plans.robot_context("R0", T0)
    assert _kind(parked) == "park" and parked[END_IN] == pytest.approx(-30 / END_SCALE_S)
    assert plans.robot_context("R1", T0)[END_IN] == pytest.approx(-END_CLIP)


def test_no_kind_column_an_unknown_kind_and_no_plan_each_read_as_said():
    no_kinds = KnownPlans(_plans([("R0", T0 + 10, T0 - 1, None)], with_kind=False)).robot_context("R0", T0)
    assert _kind(no_kinds) is None and no_kinds[KIND_UNKNOWN] == 1.0 and no_kinds[KNOWN] == 1.0
    other = KnownPlans(_plans([("R0", T0 + 10, T0 - 1, "teleport")])).robot_context("R0", T0)
    assert _kind(other) is None and other[KIND_UNKNOWN] == 1.0
    plans = KnownPlans(_plans([("R0", T0 + 10, T0 + 5, "fetch")]))  # issued after the start: nothing known
    np.testing.assert_array_equal(plans.robot_context("R0", T0), no_context(()))
    np.testing.assert_array_equal(plans.robot_context("R9", T0), no_context(()))
    assert no_context(()).tolist() == [0.0] * len(PLAN_KINDS) + [1.0, 0.0, 0.0]


def test_the_batch_context_is_each_slots_robot_context():
    plans = KnownPlans(_plans([("R0", T0 + 10, T0 - 1, "fetch"), ("R1", T0 + 40, T0 - 1, "return")]))
    ids = np.array([["R0", "R1"], ["R1", "R2"]])
    starts = np.array([T0, T0 + 20])
    batch = plans.context(ids, starts)
    assert batch.shape == (2, 2, PLAN_CONTEXT_FEATURES) and batch.dtype == np.float32
    for i in range(2):
        for j in range(2):
            np.testing.assert_array_equal(batch[i, j], plans.robot_context(ids[i, j], starts[i]))


def test_kind_codes_map_the_documented_kinds_and_nothing_else():
    codes = kind_codes(np.array(["fetch", "charge", None, "FETCH", 3], dtype=object), 5)
    assert codes.tolist() == [0, PLAN_KINDS.index("charge"), -1, -1, -1]
    assert kind_codes(None, 3).tolist() == [-1, -1, -1]
