"""Analytical baselines against exact solutions (a unicycle at constant v, omega draws a known arc)."""

from __future__ import annotations

import math

import pytest
import torch

from pincode.baselines.constant_velocity import ConstantVelocityForecaster
from pincode.baselines.unicycle import UnicycleForecaster
from pincode.core.angles import wrap_angle
from pincode.core.errors import DataError
from pincode.core.unicycle import integrate_unicycle


def _arc(x0, y0, th0, v, w, t):
    """Exact unicycle pose at times ``t`` under constant ``v, w`` (w != 0)."""
    th = th0 + w * t
    return torch.stack(
        (x0 + v / w * (torch.sin(th) - math.sin(th0)), y0 - v / w * (torch.cos(th) - math.cos(th0)), wrap_angle(th)),
        dim=-1,
    )


def test_unicycle_reproduces_an_exact_circle():
    batch, robots, steps = 2, 3, 241
    v = torch.tensor([[1.0, 0.5, 1.5], [0.3, 1.2, 0.8]], dtype=torch.float64)
    w = torch.tensor([[0.1, -0.2, 0.05], [0.3, -0.07, 0.15]], dtype=torch.float64)
    init = torch.tensor(
        [[[1.0, 2.0, 0.3], [-4.0, 0.5, -2.0], [0.0, 0.0, 3.0]], [[5.0, -1.0, 1.0], [0.0, 3.0, -3.1], [2.0, 2.0, 0.0]]],
        dtype=torch.float64,
    )
    controls = torch.stack((v[..., None].expand(-1, -1, steps), w[..., None].expand(-1, -1, steps)), dim=-1)
    poses = UnicycleForecaster().forecast(init, controls, 1.0)
    t = torch.arange(steps, dtype=torch.float64)
    for b in range(batch):
        for r in range(robots):
            exact = _arc(*init[b, r].tolist(), v[b, r].item(), w[b, r].item(), t)
            assert torch.allclose(poses[b, r, :, :2], exact[:, :2], atol=2e-4), (b, r)
            assert wrap_angle(poses[b, r, :, 2] - exact[:, 2]).abs().max() < 1e-9
    # the full circle closes: after 2 pi / w seconds the robot is back at its start
    period = torch.tensor([[[1.0, 0.25]]], dtype=torch.float64).expand(1, 1, 2001, 2)  # w = 0.25, dt = pi/250
    back = integrate_unicycle(torch.zeros(1, 1, 3, dtype=torch.float64), period, 2 * math.pi / 0.25 / 2000)
    assert back[0, 0, -1].abs().max() < 1e-9


def test_unicycle_straight_line_and_in_place_rotation_are_exact():
    controls = torch.tensor([1.0, 0.0]).expand(1, 1, 11, 2).clone()
    controls[0, 0, 6] = 0.0  # stop ...
    controls[0, 0, 7:] = torch.tensor([0.0, 0.5])  # ... and rotate in place
    poses = integrate_unicycle(torch.tensor([[[0.0, 0.0, math.pi / 2]]]), controls, 1.0)
    assert torch.allclose(poses[0, 0, 5], torch.tensor([0.0, 5.0, math.pi / 2]), atol=1e-5)
    # the step 5 -> 6 ramps v from 1 to 0 (linear interpolation): half a metre
    assert torch.allclose(poses[0, 0, 6, :2], torch.tensor([0.0, 5.5]), atol=2e-3)
    assert torch.allclose(poses[0, 0, -1, :2], poses[0, 0, 6, :2], atol=1e-6)
    assert math.isclose(poses[0, 0, -1, 2].item(), math.pi / 2 + 0.25 + 3 * 0.5 - 2 * math.pi, abs_tol=1e-5)  # wrapped


def test_constant_velocity_holds_the_initial_velocity_and_ignores_future_controls():
    init = torch.tensor([[[1.0, 1.0, math.pi / 4]]])
    controls = torch.zeros(1, 1, 6, 2)
    controls[0, 0, 0] = torch.tensor([math.sqrt(2.0), 0.4])
    controls[0, 0, 1:] = torch.tensor([5.0, 2.0])  # never read
    poses = ConstantVelocityForecaster().forecast(init, controls, 1.0)
    expect_x = 1.0 + torch.arange(6.0)
    assert torch.allclose(poses[0, 0, :, 0], expect_x, atol=1e-5)
    assert torch.allclose(poses[0, 0, :, 1], expect_x, atol=1e-5)
    assert torch.allclose(poses[0, 0, :, 2], torch.full((6,), math.pi / 4))


@pytest.mark.parametrize("forecaster", [UnicycleForecaster(), ConstantVelocityForecaster()])
def test_bad_shapes_are_refused_by_name(forecaster):
    with pytest.raises(DataError, match="initial_pose must be"):
        forecaster.forecast(torch.zeros(2, 3), torch.zeros(2, 3, 5, 2), 1.0)
    with pytest.raises(DataError, match="controls must be"):
        forecaster.forecast(torch.zeros(2, 3, 3), torch.zeros(2, 4, 5, 2), 1.0)


def test_stationary_holds_the_initial_pose_whatever_the_controls():
    from pincode.baselines.registry import analytic_baseline

    initial = torch.tensor([[[1.0, -2.0, 0.3], [4.0, 5.0, -3.0]]])
    controls = torch.randn(1, 2, 11, 2)
    poses = analytic_baseline("stationary").forecast(initial, controls, 1.0)
    assert poses.shape == (1, 2, 11, 3)
    assert torch.equal(poses, initial[:, :, None].expand(-1, -1, 11, -1))
    poses[0, 0, 3, 0] = 99.0  # a copy, not a view of the input
    assert initial[0, 0, 0] == 1.0
