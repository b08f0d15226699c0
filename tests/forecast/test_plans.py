"""Controls from plans: straight legs, turns in place, the exact 1 s averaging."""

import numpy as np
import pytest

from pincode.forecast.plans import controls_from_waypoints


def test_straight_line_plan_gives_constant_speed_and_no_turn():
    waypoints = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    controls = controls_from_waypoints(waypoints, np.array([0.0, 10.0]), start_s=0.0, horizon_s=12)
    assert np.allclose(controls[:10, 0], 1.0)
    assert np.allclose(controls[10:, 0], 0.0)
    assert np.allclose(controls[:, 1], 0.0)


def test_turn_in_place_gives_turn_rate_and_no_speed():
    waypoints = np.array([[2.0, 3.0, 0.0], [2.0, 3.0, np.pi / 2]])
    controls = controls_from_waypoints(waypoints, np.array([5.0, 7.0]), start_s=5.0, horizon_s=3)
    assert np.allclose(controls[:, 0], 0.0)
    assert np.allclose(controls[:2, 1], np.pi / 4)
    assert np.allclose(controls[2:, 1], 0.0)


def test_turn_across_pi_takes_the_short_way():
    waypoints = np.array([[0, 0, np.pi - 0.1], [0, 0, -np.pi + 0.1]])
    controls = controls_from_waypoints(waypoints, np.array([0.0, 1.0]), start_s=0.0, horizon_s=0)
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
