"""True trajectories: kinematic limits, non-holonomic motion, no two robots in one cell."""

from __future__ import annotations

import numpy as np
import pytest

from pincode.sim import SimConfig, true_day


@pytest.fixture(scope="module")
def day():
    config = SimConfig(robots=10, days=1, seed=5, peak_tasks_per_robot_h=14.0)
    layout, plan, trajs = true_day(config, 0)
    return config, layout, plan, trajs


def test_plan_is_busy_enough(day):
    config, _, plan, trajs = day
    assert plan.tasks > 10 * 60
    moving = [np.mean(np.abs(tr.velocities()[0]) > 0.01) for tr in trajs]
    assert 0.05 < np.mean(moving) < 0.5


def test_kinematic_limits_are_never_exceeded(day):
    config, _, _, trajs = day
    for tr in trajs:
        dt = tr.dt_s
        speed = np.hypot(np.diff(tr.x), np.diff(tr.y)) / dt
        omega = np.diff(tr.theta) / dt
        assert speed.max() <= config.v_max
        assert np.abs(np.diff(speed)).max() / dt <= config.a_max
        assert np.abs(omega).max() <= config.omega_max
        assert np.abs(np.diff(omega)).max() / dt <= config.alpha_max
        # the limits are actually approached (the test would catch a sloppy profile)
    assert (
        max(np.hypot(np.diff(t.x), np.diff(t.y)).max() / t.dt_s for t in trajs)
        > 0.8 * config.v_max * config.plan_margin
    )
    assert max(np.abs(np.diff(t.theta)).max() / t.dt_s for t in trajs) > 0.8 * config.omega_max * config.plan_margin


def test_motion_is_non_holonomic_and_rotations_are_in_place(day):
    _, _, _, trajs = day
    for tr in trajs:
        mid = 0.5 * (tr.theta[1:] + tr.theta[:-1])
        lateral = (-np.diff(tr.x) * np.sin(mid) + np.diff(tr.y) * np.cos(mid)) / tr.dt_s
        assert np.abs(lateral).max() < 0.02  # m/s sideways: essentially none
        v, w = tr.velocities()
        spinning = np.abs(w) > 0.5
        assert spinning.any() and np.abs(v[spinning]).max() < 0.1  # turning happens (almost) on the spot


def test_no_two_robots_ever_share_a_cell(day):
    _, layout, _, trajs = day
    x = np.stack([t.x for t in trajs])
    y = np.stack([t.y for t in trajs])
    cells = layout.cell_of(x, y)  # (robots, ticks) at 10 Hz
    assert (cells >= 0).all()
    ordered = np.sort(cells, axis=0)
    assert not (np.diff(ordered, axis=0) == 0).any()
    # and robots do come close: some pairs are within two cells of each other at some tick
    d = np.hypot(x[:, None, ::50] - x[None, :, ::50], y[:, None, ::50] - y[None, :, ::50])
    d[np.arange(len(trajs)), np.arange(len(trajs))] = np.inf
    assert d.min() < 2.5 * layout.cell_m


def test_fleet_is_parked_at_midnight_so_days_join_up(day):
    _, layout, plan, trajs = day
    for rd, tr in zip(plan.robots, trajs):
        hx, hy = layout.centre(rd.home_cell)
        for k in (0, -1):
            assert abs(tr.x[k] - hx) < 1e-6 and abs(tr.y[k] - hy) < 1e-6
            assert abs(np.remainder(tr.theta[k] - rd.home_theta + np.pi, 2 * np.pi) - np.pi) < 1e-6


def test_plan_waypoints_are_reached_at_their_planned_times(day):
    _, layout, plan, trajs = day
    rows = plan.waypoints[::7]
    assert {"fetch", "carry", "dwell", "return"} <= {r[6] for r in plan.waypoints}
    for robot, _, _, t_s, cell, _, _, _ in rows:
        tr = trajs[robot]
        k = int(round((t_s + 0.5) / tr.dt_s))  # half a second after arrival: the lag has settled
        cx, cy = layout.centre(cell)
        assert np.hypot(tr.x[k] - cx, tr.y[k] - cy) < 0.15
