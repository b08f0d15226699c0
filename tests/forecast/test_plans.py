"""Controls from plans: straight legs, turns in place, the exact 1 s averaging centred on each sample."""

import numpy as np
import pytest

from pincode.data.plan_controls import controls_from_waypoints


def test_straight_line_plan_gives_constant_speed_and_no_turn():
    waypoints = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    controls = controls_from_waypoints(waypoints, np.array([0.0, 10.0]), start_s=0.0, horizon_s=12)
    assert controls[0, 0] == pytest.approx(0.5)  # [-0.5, 0.5): half of it before the plan starts
    assert np.allclose(controls[1:10, 0], 1.0)
    assert controls[10, 0] == pytest.approx(0.5)
    assert np.allclose(controls[11:, 0], 0.0)
    assert np.allclose(controls[:, 1], 0.0)


def test_turn_in_place_gives_turn_rate_and_no_speed():
    waypoints = np.array([[2.0, 3.0, 0.0], [2.0, 3.0, np.pi / 2]])
    controls = controls_from_waypoints(waypoints, np.array([5.0, 7.0]), start_s=5.0, horizon_s=3)
    assert np.allclose(controls[:, 0], 0.0)
    assert np.allclose(controls[:, 1], [np.pi / 8, np.pi / 4, np.pi / 8, 0.0])
    assert controls[:, 1].sum() == pytest.approx(np.pi / 2)


def test_turn_across_pi_takes_the_short_way():
    waypoints = np.array([[0, 0, np.pi - 0.1], [0, 0, -np.pi + 0.1]])
    controls = controls_from_waypoints(waypoints, np.array([0.0, 1.0]), start_s=0.5, horizon_s=0)
    assert controls[0, 1] == pytest.approx(0.2)


def test_integrated_plan_controls_reach_the_waypoint():
    waypoints = np.array([[0, 0, 0], [3.3, 0, 0], [3.3, 0, 1.0], [3.3, 2.2, 1.0]])
    arrival = np.array([0.4, 3.7, 5.2, 9.9])
    controls = controls_from_waypoints(waypoints, arrival, start_s=0.0, horizon_s=12)
    assert controls[:, 0].sum() == pytest.approx(3.3 + 2.2)
    assert controls[:, 1].sum() == pytest.approx(1.0)


def test_non_increasing_times_name_the_waypoint():
    with pytest.raises(ValueError, match="waypoint 2 does not"):
        controls_from_waypoints(np.zeros((3, 3)), np.array([0.0, 1.0, 1.0]), 0.0, 5)


# ---- rest to rest (PlanKinematics): wait, rotate in place, drive straight, arrive on time --------------------
from pincode.data.plan_controls import PlanKinematics  # noqa: E402


def _integrate(controls, pose):
    """Exact unicycle over 0.01 s sub-steps of piecewise-constant 1 s controls."""
    x, y, th = pose
    for v, w in controls:
        for _ in range(100):
            th += w * 0.01 / 2
            x, y = x + v * 0.01 * np.cos(th), y + v * 0.01 * np.sin(th)
            th += w * 0.01 / 2
    return np.array([x, y, th])


def test_rest_to_rest_straight_line_covers_the_leg_and_rests_on_time():
    kin = PlanKinematics()
    controls = controls_from_waypoints(
        np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]]), np.array([0.0, 10.0]), 0.0, 12, kin
    )
    assert controls[:, 0].sum() == pytest.approx(10.0)
    assert np.allclose(controls[:, 1], 0.0)
    assert np.allclose(controls[11:, 0], 0.0) and controls[10, 0] < 0.1  # at rest on arrival
    assert controls[:, 0].max() <= kin.v_mps + 1e-9  # the leg has time to spare: within the limits
    assert controls[0, 0] > 0.0  # 10 / 1.35 + 1.5 = 8.9 s at the limits, stretched to 10 s: no wait
    waiting = controls_from_waypoints(
        np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]]), np.array([0.0, 10.0]), 0.0, 12, PlanKinematics(max_stretch=1.0)
    )
    assert waiting[0, 0] == pytest.approx(0.0) and waiting[:, 0].sum() == pytest.approx(10.0)  # waits 1.1 s first


def test_rest_to_rest_long_dwell_waits_then_moves():
    # 1.2 m in 30 s (a station dwell): stand, then the move at the slowest plausible profile, arriving on time
    controls = controls_from_waypoints(
        np.array([[0.0, 0.0, 0.0], [1.2, 0.0, 0.0]]), np.array([0.0, 30.0]), 0.0, 31, PlanKinematics()
    )
    assert np.allclose(controls[:25, 0], 0.0) and controls[:, 0].sum() == pytest.approx(1.2)
    assert np.allclose(controls[31:, 0], 0.0) and controls[30, 0] < 0.1


def test_rest_to_rest_turn_in_place():
    controls = controls_from_waypoints(
        np.array([[2.0, 3.0, 0.0], [2.0, 3.0, np.pi / 2]]), np.array([5.0, 8.0]), 5.0, 4, PlanKinematics()
    )
    assert np.allclose(controls[:, 0], 0.0)
    assert controls[:, 1].sum() == pytest.approx(np.pi / 2)
    assert controls[4:, 1] == pytest.approx([0.0])


def test_rest_to_rest_turn_then_drive_ends_on_the_waypoint():
    # south, then turn left to face east and drive 6 m: the constant-rate reading draws an arc instead
    waypoints = np.array([[7.8, 3.0, -np.pi / 2], [7.8, 1.8, -np.pi / 2], [13.8, 1.8, 0.0]])
    arrival = np.array([0.0, 3.0, 12.0])
    rest = controls_from_waypoints(waypoints, arrival, 0.0, 14, PlanKinematics())
    end = _integrate(rest, waypoints[0])
    assert np.linalg.norm(end[:2] - waypoints[-1, :2]) < 0.15  # turn and drive share at most one 1 s sample
    assert end[2] == pytest.approx(0.0, abs=1e-9)
    arc = _integrate(controls_from_waypoints(waypoints, arrival, 0.0, 14), waypoints[0])
    assert np.linalg.norm(arc[:2] - waypoints[-1, :2]) > 1.0


def test_rest_to_rest_short_leg_runs_faster_to_arrive_on_time():
    controls = controls_from_waypoints(
        np.array([[0.0, 0.0, 0.0], [6.0, 0.0, 0.0]]), np.array([0.0, 3.0]), 0.0, 4, PlanKinematics()
    )
    assert controls[:, 0].sum() == pytest.approx(6.0)
    assert np.allclose(controls[4:, 0], 0.0) and controls[:, 0].max() > PlanKinematics().v_mps  # faster than the limit


def test_plan_kinematics_validates_its_fields():
    with pytest.raises(Exception, match="v_mps"):
        PlanKinematics(v_mps=0.0)


def test_the_batched_rest_to_rest_reading_equals_the_per_plan_one():
    """``rest_to_rest_batch`` (padded legs, used for every dataset batch) gives each plan's
    ``controls_from_waypoints`` exactly, whatever the number of legs."""
    from pincode.data.plan_controls import PlanKinematics, controls_from_waypoints, rest_to_rest_batch

    rng = np.random.default_rng(4)
    kin = PlanKinematics()
    plans = []
    for k in (2, 3, 5, 8):
        times = 100.0 + np.cumsum(rng.uniform(1.0, 20.0, k))
        way = np.column_stack([rng.uniform(0, 30, k), rng.uniform(0, 30, k), rng.uniform(-3, 3, k)])
        plans.append((way, times, float(times[0] + rng.uniform(-5, 10))))
    width = max(p[1].shape[0] for p in plans)
    wp = np.stack([np.vstack([w, np.repeat(w[-1:], width - len(t), 0)]) for w, t, _ in plans])
    tt = np.stack([np.r_[t, np.repeat(t[-1], width - len(t))] for _, t, _ in plans])
    got = rest_to_rest_batch(wp, tt, np.array([s for *_, s in plans]), 60, kin)
    for p, (w, t, s) in enumerate(plans):
        assert np.allclose(got[p], controls_from_waypoints(w, t, s, 60, kin), atol=1e-12)
    assert np.abs(got).sum() > 1.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_half_turn_is_read_in_the_configured_direction(sign):
    """Headings -pi/2 -> pi/2 wrap to +pi or -pi by rounding alone: the reading turns ``half_turn_sign * pi``,
    per plan and batched alike (the simulator's planner always turns counter-clockwise)."""
    from pincode.data.plan_controls import rest_to_rest_batch

    waypoints = np.array([[1.0, 1.0, -np.pi / 2], [1.0, 1.0, np.pi / 2]])
    arrival = np.array([0.0, 6.0])
    kin = PlanKinematics(half_turn_sign=sign)
    single = controls_from_waypoints(waypoints, arrival, 0.0, 8, kin)
    batched = rest_to_rest_batch(waypoints[None], arrival[None], np.array([0.0]), 8, kin)[0]
    assert single[:, 1].sum() == pytest.approx(sign * np.pi)
    assert np.allclose(single, batched)
    quarter = np.array([[1.0, 1.0, -np.pi / 2], [1.0, 1.0, -np.pi]])  # never ambiguous: the short way
    assert controls_from_waypoints(quarter, arrival, 0.0, 8, kin)[:, 1].sum() == pytest.approx(-np.pi / 2)


def test_plan_kinematics_rejects_a_bad_anchor_or_half_turn():
    from pincode.core.errors import ConfigError

    with pytest.raises(ConfigError, match="anchor_below_mps"):
        PlanKinematics(anchor_below_mps=-0.1)
    with pytest.raises(ConfigError, match="half_turn_sign"):
        PlanKinematics(half_turn_sign=0.0)


def _standing_behind_its_plan():
    """A robot whose plan part (issued at 0) turns it a quarter and drives 6 m east, to arrive at 20 s: at
    ``t0 = 12`` the plan has it well under way, but it still stands at the origin facing north."""
    import pandas as pd

    from pincode.data.known_plans import KnownPlans

    frame = pd.DataFrame(
        {
            "robot_id": ["r1", "r1"],
            "x": [0.0, 6.0],
            "y": [0.0, 0.0],
            "theta": [np.pi / 2, 0.0],
            "planned_s": [0.0, 20.0],
            "issued_s": [0.0, 0.0],
        }
    )
    return KnownPlans(frame), np.array([0.0, 0.0, np.pi / 2])


def test_a_robot_standing_behind_its_plan_is_read_from_where_it_stands():
    """Anchored (``|v| < anchor_below_mps``): the reference from t0 turns the whole quarter and drives the
    whole 6 m, so integrated from the robot's pose it ends on the waypoint; not anchored (no speed, or a
    robot moving faster than the threshold) it only runs the rest of the leg as planned, and misses it."""
    plans, pose = _standing_behind_its_plan()
    kin = PlanKinematics(anchor_below_mps=0.3)
    anchored, coverage = plans.robot("r1", 12.0, 12, pose, kin, start_speed=0.0)
    end = _integrate(anchored, pose)
    assert np.linalg.norm(end[:2] - [6.0, 0.0]) < 0.2 and end[2] == pytest.approx(0.0, abs=1e-6)
    assert coverage == pytest.approx(8.0 / 12.0)
    as_planned, _ = plans.robot("r1", 12.0, 12, pose, kin, start_speed=None)
    cruising, _ = plans.robot("r1", 12.0, 12, pose, kin, start_speed=0.8)
    assert np.array_equal(as_planned, cruising)
    # as planned, the turn was due before t0: from a robot still facing north it drives the wrong way
    assert as_planned[:, 1].sum() < np.pi / 2 - 0.5
    assert np.linalg.norm(_integrate(as_planned, pose)[:2] - [6.0, 0.0]) > 3
    batch, _ = plans.references(np.array([["r1"]]), np.array([12.0]), 12, pose[None, None], kin, np.array([[0.0]]))
    assert np.allclose(batch[0, 0], anchored)
