"""Physics-informed loss terms against exact trajectories."""

import math

import torch

from pincode.model.losses import (
    LossWeights,
    acceleration_loss,
    forecast_losses,
    prediction_loss,
    unicycle_loss,
    unicycle_residual,
)
from tests.model.synthetic import euler_unicycle


def random_controls(b=2, r=3, t=12, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.stack((torch.rand(b, r, t, generator=g), torch.rand(b, r, t, generator=g) - 0.5), -1).double()


def test_unicycle_residual_is_zero_on_an_exact_unicycle_trajectory():
    controls = random_controls()
    initial = torch.tensor([[0.0, 0.0, 3.0]]).expand(2, 3, 3).double()  # heading near pi: wraps along the way
    poses = euler_unicycle(initial, controls, 0.5)
    wrapped = torch.cat((poses[..., :2], torch.atan2(torch.sin(poses[..., 2:]), torch.cos(poses[..., 2:]))), -1)
    assert unicycle_residual(wrapped, controls, 0.5).abs().max() < 1e-12
    assert unicycle_loss(wrapped, controls, 0.5) < 1e-20
    # the residual sees a wrong control
    assert unicycle_loss(wrapped, controls * 1.1, 0.5) > 1e-4


def test_prediction_loss_wraps_heading_and_ignores_t0():
    target = torch.zeros(1, 1, 3, 3)
    target[..., 2] = math.pi - 0.01
    pred = target.clone()
    pred[..., 2] = -math.pi + 0.01  # 0.02 rad apart across the cut
    pred[:, :, 0, 0] = 100.0  # t = 0 is given, not scored
    assert abs(prediction_loss(pred, target).item() - 0.02**2) < 1e-6
    pred[:, :, 1:, 0] = 3.0
    assert abs(prediction_loss(pred, target).item() - (9 + 0.02**2)) < 1e-4


def test_acceleration_loss_zero_at_constant_speed_and_known_otherwise():
    t = torch.arange(6.0)
    straight = torch.stack((2 * t, torch.zeros(6), torch.zeros(6)), -1).view(1, 1, 6, 3)
    assert acceleration_loss(straight, 1.0) < 1e-6
    standing = torch.zeros(1, 1, 6, 3, requires_grad=True)
    loss = acceleration_loss(standing, 1.0)
    loss.backward()
    assert torch.isfinite(standing.grad).all()  # sqrt at standstill keeps a finite gradient
    speeding = torch.stack((t**2, torch.zeros(6), torch.zeros(6)), -1).view(1, 1, 6, 3)  # speed 1,3,5,7,9
    assert abs(acceleration_loss(speeding, 1.0).item() - 4.0) < 1e-4


def test_forecast_losses_weights_and_terms():
    controls = random_controls().float()
    target = euler_unicycle(torch.zeros(2, 3, 3), controls, 1.0)
    pred = target + 0.1
    terms = forecast_losses(pred, target, controls, 1.0, LossWeights(1.0, 10.0, 10.0))
    assert set(terms) == {"loss", "pred", "uni", "acc"}
    expected = terms["pred"] + 10 * terms["uni"] + 10 * terms["acc"]
    assert torch.allclose(terms["loss"], expected)
    only_pred = forecast_losses(pred, target, controls, 1.0, LossWeights(1.0, 0.0, 0.0))
    assert torch.allclose(only_pred["loss"], terms["pred"])
