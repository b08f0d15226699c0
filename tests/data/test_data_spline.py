"""Exact solutions for the 1 Hz spline resampler (pure maths, no storage)."""

import numpy as np
import pytest

from pincode.core.angles import wrap_angle
from pincode.data.spline import dedupe_sorted, resample_segment, segment_bounds, spikes, step_speed


def circle(t, radius=10.0, rate=0.05, phase=0.3):
    """A robot driving a circle counter-clockwise: pose and controls at times t."""
    a = phase + rate * t
    pose = np.column_stack([radius * np.cos(a), radius * np.sin(a), wrap_angle(a + np.pi / 2)])
    controls = np.column_stack([np.full_like(t, radius * rate), np.full_like(t, rate)])
    return pose, controls


def irregular_times(n, seed=0, start=0.37):
    return start + np.cumsum(np.random.default_rng(seed).uniform(0.7, 1.3, n))


def test_circle_resampled_within_tolerance_of_analytic_pose():
    t = irregular_times(600)
    pose, controls = circle(t)
    res = resample_segment(t, pose, controls)
    assert res.t[0] == int(np.ceil(t[0])) and res.t[-1] == int(np.floor(t[-1]))
    assert np.array_equal(np.diff(res.t), np.ones(res.t.shape[0] - 1))
    truth, truth_controls = circle(res.t.astype(float))
    assert np.abs(res.series[:, :2] - truth[:, :2]).max() < 1e-4
    assert np.abs(wrap_angle(res.series[:, 2] - truth[:, 2])).max() < 1e-5
    assert np.abs(res.series[:, 3:] - truth_controls).max() < 1e-9  # logged constants stay constant
    assert not res.derived.any()


def test_derived_controls_of_known_trajectory_match_truth():
    t = irregular_times(400, seed=1)
    pose, controls = circle(t, radius=6.0, rate=-0.12)
    res = resample_segment(t, pose, None)
    assert res.derived.all()
    inner = slice(3, -3)  # the not-a-knot ends are less exact
    # heading a + pi/2 while the angle decreases: the robot reverses round the circle, v = R * rate < 0
    assert np.abs(res.series[inner, 3] - 6.0 * -0.12).max() < 2e-3
    assert np.abs(res.series[inner, 4] - -0.12).max() < 2e-3


def test_derived_speed_is_signed_along_heading_for_a_reversing_robot():
    t = irregular_times(200, seed=2)
    heading = 0.8
    pose = np.column_stack([-0.5 * t * np.cos(heading), -0.5 * t * np.sin(heading), np.full_like(t, heading)])
    res = resample_segment(t, pose, None)
    assert np.allclose(res.series[:, 3], -0.5, atol=1e-9)
    assert np.allclose(res.series[:, 4], 0.0, atol=1e-9)


def test_heading_crossing_pi_many_times_has_no_2pi_spikes():
    t = irregular_times(300, seed=3)
    rate = 2.0  # rad/s: crosses +-pi every ~3 s, ~95 times
    pose = np.column_stack([np.zeros_like(t), np.zeros_like(t), wrap_angle(rate * t)])
    res = resample_segment(t, pose, None)
    theta = res.series[:, 2]
    assert np.all(theta > -np.pi) and np.all(theta <= np.pi)
    step = wrap_angle(np.diff(theta))
    assert np.abs(step - rate).max() < 1e-3  # every second turns by 2 rad, never 2 - 2pi
    assert np.abs(res.series[3:-3, 4] - rate).max() < 1e-3  # omega from the unwrapped spline
    crossings = np.sum(np.abs(np.diff(theta)) > np.pi)
    assert crossings > 90


def test_segment_bounds_split_at_30s_and_2h_gaps():
    t = np.concatenate([np.arange(0, 100.0), np.arange(130, 200.0), np.arange(7400, 7500.0)])
    bounds = segment_bounds(t, max_gap_s=5.0)
    assert bounds.tolist() == [[0, 100], [100, 170], [170, 270]]
    assert segment_bounds(t, max_gap_s=10000.0).tolist() == [[0, 270]]
    assert segment_bounds(np.array([5.0]), 5.0).tolist() == [[0, 1]]
    assert segment_bounds(np.zeros(0), 5.0).shape == (0, 2)


def test_a_gap_of_exactly_the_limit_is_bridged():
    t = np.array([0.0, 1.0, 6.0, 7.0])
    assert segment_bounds(t, 5.0).tolist() == [[0, 4]]


def test_dedupe_keeps_first_of_equal_times():
    assert dedupe_sorted(np.array([1, 1, 2, 3, 3, 3])).tolist() == [True, False, True, True, False, False]


def test_segment_bounds_lo_hi_and_too_short():
    t = np.array([0.5, 1.5, 2.5, 3.5])
    pose, controls = circle(t)
    res = resample_segment(t, pose, controls, lo=2, hi=3)
    assert res.t.tolist() == [2]
    with pytest.raises(ValueError, match="at least 2 records"):
        resample_segment(t[:1], pose[:1], None)
    empty = resample_segment(np.array([0.2, 0.8]), pose[:2], None)
    assert empty.t.shape == (0,) and empty.series.shape == (0, 5)


def test_near_duplicates_are_dropped():
    t = np.array([0.0, 0.01, 1.0, 2.0, 2.0, 3.0])
    assert dedupe_sorted(t, 0.05).tolist() == [True, False, True, True, False, True]


def test_a_position_spike_is_found_and_a_persistent_jump_is_not_a_spike():
    t = np.arange(10.0)
    xy = np.column_stack([0.5 * t, np.zeros(10)])
    xy[4, 0] = 1.0e6  # a corrupt fix
    assert np.flatnonzero(spikes(t, xy, 5.0)).tolist() == [4]
    moved = np.column_stack([0.5 * t, np.zeros(10)])
    moved[6:, 0] += 40.0  # relocalised 40 m away and stays there
    assert not spikes(t, moved, 5.0).any()
    assert np.flatnonzero(step_speed(t, moved) > 5.0).tolist() == [5]
    assert segment_bounds(t, 5.0, breaks=step_speed(t, moved) > 5.0).tolist() == [[0, 6], [6, 10]]


def test_missing_logged_controls_are_derived_only_where_missing():
    t = irregular_times(120, seed=5)
    pose, controls = circle(t)
    controls = controls.copy()
    controls[40:60] = np.nan  # ~20 s of null odometry
    res = resample_segment(t, pose, controls)
    g = res.t.astype(float)
    hole = (g > t[39]) & (g < t[60])
    assert res.derived[hole].all() and not res.derived[~hole].any()
    _, truth = circle(g)
    assert np.abs(res.series[:, 3:] - truth).max() < 1e-3  # derived values agree with the logged ones
