"""The trapezoid physics residual is zero on exact arcs; a field that reads X'(t) sees the controls, causally."""

import dataclasses
import math

import pytest
import torch

from pincode.core.stats import NormStats
from pincode.model.config import ModelConfig
from pincode.model.losses import LossWeights, forecast_losses, prediction_loss, unicycle_residual
from pincode.model.pincode_model import PINCoDE


def arc_poses(v: torch.Tensor, w: torch.Tensor, dt: float) -> torch.Tensor:
    """Exact unicycle poses ``(1, 1, T, 3)`` under controls constant within each step (``v, w`` of shape (T-1,))."""
    x, y, th = [0.0], [0.0], [0.3]
    for vk, wk in zip(v.tolist(), w.tolist()):
        t0 = th[-1]
        if abs(wk) < 1e-12:
            x.append(x[-1] + vk * dt * math.cos(t0))
            y.append(y[-1] + vk * dt * math.sin(t0))
        else:
            x.append(x[-1] + vk / wk * (math.sin(t0 + wk * dt) - math.sin(t0)))
            y.append(y[-1] - vk / wk * (math.cos(t0 + wk * dt) - math.cos(t0)))
        th.append(t0 + wk * dt)
    th_t = torch.tensor(th, dtype=torch.float64)
    th_w = torch.atan2(torch.sin(th_t), torch.cos(th_t))
    return torch.stack((torch.tensor(x, dtype=torch.float64), torch.tensor(y, dtype=torch.float64), th_w), -1)[
        None, None
    ]


def test_trapezoid_residual_is_zero_on_exact_arcs_where_euler_is_not():
    dt = 1.0
    v = torch.tensor([0.0, 0.5, 1.2, 1.2, 0.4, 0.0], dtype=torch.float64)
    w = torch.tensor([0.0, 0.3, -0.8, 1.5, 0.0, 1.2], dtype=torch.float64)
    poses = arc_poses(v, w, dt)
    # samples whose trapezoid average over each step is that step's constant control
    u = torch.zeros(1, 1, 7, 2, dtype=torch.float64)
    for k in range(6):
        u[0, 0, k + 1, 0] = 2 * v[k] - u[0, 0, k, 0]
        u[0, 0, k + 1, 1] = 2 * w[k] - u[0, 0, k, 1]
    trap = unicycle_residual(poses, u, dt, "trapezoid")
    assert trap.abs().max().item() < 1e-9
    assert unicycle_residual(poses, u, dt, "euler").abs().max().item() > 0.1


def test_distance_loss_is_the_mean_euclidean_error_plus_heading():
    pred = torch.zeros(1, 2, 3, 3)
    target = torch.zeros(1, 2, 3, 3)
    target[..., 1:, 0] = 3.0
    target[..., 1:, 1] = 4.0
    target[..., 1:, 2] = 0.5
    assert prediction_loss(pred, target, "distance").item() == pytest.approx(5.5, abs=1e-5)
    assert prediction_loss(pred, target, "mse").item() == pytest.approx(25.25, abs=1e-5)
    assert prediction_loss(pred, target, "position").item() == pytest.approx(5.0, abs=1e-5)  # ADE: no heading
    terms = forecast_losses(pred, target, torch.zeros(1, 2, 3, 2), 1.0, LossWeights(1.0, 0.0, 0.0, "distance"))
    assert terms["loss"].item() == pytest.approx(5.5, abs=1e-5)


BASE = ModelConfig(
    layout="per_robot",
    latent_per_robot=4,
    ae_skip=True,
    ae_hidden=8,
    ae_layers=2,
    field_hidden=16,
    field_hidden_layers=1,
    unicycle_prior=True,
    zero_init_field=False,
    field_inputs="latent_controls",
    step_s=0.5,
)


def test_a_field_that_reads_the_controls_changes_with_them_and_only_from_then_on():
    torch.manual_seed(0)
    model = PINCoDE(BASE, NormStats(pos_std=5.0, v_std=0.5, omega_std=0.4)).eval()
    assert model.vector_field.extra_features == 6
    pose = torch.tensor([[[1.0, 2.0, 0.7]]])
    a = torch.full((1, 1, 21, 2), 0.4)
    b = a.clone()
    b[:, :, 12:, 1] = -0.6  # a turn from t = 12 s on
    with torch.no_grad():
        pa, pb = model.forecast(pose, a, 1.0), model.forecast(pose, b, 1.0)
    assert torch.allclose(pa[:, :, :12], pb[:, :, :12], atol=1e-6), "the forecast before t = 11 s reads later controls"
    assert (pa[:, :, -1, :2] - pb[:, :, -1, :2]).norm() > 0.5
    # the learned part sees the controls: the same latents with other controls give another field
    plain = dataclasses.replace(BASE, field_inputs="latent")
    assert PINCoDE(plain, NormStats()).vector_field.extra_features == 0


def test_latent_controls_needs_the_per_robot_pose_latent_and_is_ignored_by_joint():
    joint = dataclasses.replace(BASE, layout="joint", unicycle_prior=False, joint_unicycle_prior=False)
    assert not joint.uses_path_features and PINCoDE(joint, NormStats()).vector_field.extra_features == 0
    with pytest.raises(Exception, match="latent_controls"):
        dataclasses.replace(BASE, latent_per_robot=3, unicycle_prior=False)


def test_relative_loss_is_one_for_the_unicycle_itself_and_weighs_every_step_alike():
    from pincode.core.unicycle import integrate_unicycle

    torch.manual_seed(0)
    target = torch.cumsum(torch.randn(4, 3, 11, 3) * 0.3, dim=2)
    controls = torch.rand(4, 3, 11, 2)
    uni = integrate_unicycle(target[:, :, 0], controls, 1.0)
    assert prediction_loss(uni, target, "relative", controls, 1.0).item() == pytest.approx(2.0, rel=1e-4)
    # halving the error at every step halves the loss, whatever the step's size
    half = target + 0.5 * (uni - target)
    half = torch.cat(
        (
            half[..., :2],
            target[..., 2:]
            + 0.5 * torch.remainder(uni[..., 2:] - target[..., 2:] + math.pi, 2 * math.pi)
            - 0.5 * math.pi,
        ),
        -1,
    )
    assert prediction_loss(half, target, "relative", controls, 1.0).item() == pytest.approx(1.0, rel=1e-3)
    with pytest.raises(ValueError, match="needs the controls"):
        prediction_loss(uni, target, "relative")
