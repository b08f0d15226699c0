"""The after-plan head: a learnt drift over the samples after the known plans end, nothing before."""

import dataclasses
import math

import pytest
import torch

from pincode.core.errors import ConfigError
from pincode.core.stats import NormStats
from pincode.model.ablations import ablate, inputs_of
from pincode.model.after_plan import MAX_SPEED_MPS, AfterPlanHead
from pincode.model.control_path import idle_after_motion
from pincode.model.mlp import last_linear
from pincode.model.pincode_model import PINCoDE
from tests.model.synthetic_history import full_model_config

STATS = NormStats(x_mean=10.0, y_mean=5.0, pos_std=8.0, v_std=0.5, omega_std=0.2, phi=0.3)
T = 21


def plans_ending_at(end: int, robots: int = 3) -> torch.Tensor:
    """``(2, robots, T, 2)`` references that move up to sample ``end`` and then rest."""
    controls = torch.zeros(2, robots, T, 2)
    controls[:, :, :end, 0] = 0.8
    controls[:, :, :end, 1] = 0.05
    return controls


def steady(head: AfterPlanHead, forward_mps: float, lateral_mps: float) -> AfterPlanHead:
    """The head set to a constant drift (weights zero, bias the drift's tanh preimage)."""
    out = last_linear(head.net)
    with torch.no_grad():
        out.weight.zero_()
        out.bias.copy_(torch.atanh(torch.tensor([forward_mps, lateral_mps]) / MAX_SPEED_MPS))
    return head


def test_the_drift_follows_the_predicted_heading_from_the_end_of_the_plans_on():
    head = steady(AfterPlanHead(8, 0, STATS.phi, 60.0), 0.5, -0.2)
    theta = torch.tensor([0.0, math.pi / 2])
    poses = torch.zeros(1, 2, T, 3)
    poses[..., 2] = theta[None, :, None]
    idle = torch.zeros(1, 2, T)
    idle[..., 11:] = 1.0  # the plans end after sample 10
    with torch.no_grad():
        out = head(poses, idle, 1.0, None)
    assert torch.equal(out[..., :11, :], poses[..., :11, :])  # nothing moves before the end
    assert torch.equal(out[..., 2], poses[..., 2])  # headings unchanged
    n = torch.arange(1, T - 10, dtype=torch.float32)  # samples of rest so far
    east, north = out[0, 0, 11:, :2].T  # heading 0: forward is +x, lateral (left) is +y
    assert torch.allclose(east, 0.5 * n, atol=1e-5) and torch.allclose(north, -0.2 * n, atol=1e-5)
    east, north = out[0, 1, 11:, :2].T  # heading pi/2: forward is +y, left is -x
    assert torch.allclose(north, 0.5 * n, atol=1e-5) and torch.allclose(east, 0.2 * n, atol=1e-5)


def test_a_model_with_the_head_starts_as_the_model_without_it_and_only_ever_moves_the_rest():
    torch.manual_seed(0)
    config = full_model_config(6, plan_context=True, site_position=True, idle_channel=True, after_plan_head=8)
    with_head = PINCoDE(config, STATS).eval()
    without = PINCoDE(dataclasses.replace(config, after_plan_head=0), STATS).eval()
    missing = without.load_state_dict(with_head.state_dict(), strict=False)
    assert not missing.missing_keys and all(k.startswith("after_plan_head.") for k in missing.unexpected_keys)
    pose, history = torch.randn(2, 3, 3), torch.randn(2, 3, 6, 5) * 0.1
    controls = plans_ending_at(9)
    with torch.no_grad():
        base = without.forecast(pose, controls, 1.0, history)
        assert torch.equal(with_head.forecast(pose, controls, 1.0, history), base)
        for p in with_head.after_plan_head.parameters():
            p.copy_(torch.randn_like(p) * 0.5)
        moved = with_head.forecast(pose, controls, 1.0, history)
    rest = idle_after_motion(controls).bool()
    assert rest[..., :9].sum() == 0 and rest[..., 9:].all()
    assert torch.equal(moved[..., :9, :], base[..., :9, :])
    assert (moved[..., 9:, :2] - base[..., 9:, :2]).abs().amax() > 0.05
    assert torch.equal(moved[..., 2], base[..., 2])


def test_the_head_trains_from_the_forecast_error_after_the_end():
    torch.manual_seed(0)
    config = full_model_config(6, plan_context=True, idle_channel=True, after_plan_head=8)
    model = PINCoDE(config, STATS)
    pose, history = torch.randn(2, 3, 3), torch.randn(2, 3, 6, 5) * 0.1
    pred = model.forecast(pose, plans_ending_at(9), 1.0, history)
    target = pred.detach().clone()
    target[..., 9:, 0] += torch.arange(1, T - 8, dtype=torch.float32)  # the truth moves on
    ((pred - target)[..., :2] ** 2).mean().backward()
    grad = last_linear(model.after_plan_head.net).bias.grad
    assert grad is not None and grad.abs().amax() > 1e-4


def test_the_head_is_an_input_of_its_own_and_the_config_checks_its_width():
    config = full_model_config(6, after_plan_head=16)
    assert config.uses_after_plan_head and inputs_of(config)["after_plan_head"] == 16
    assert inputs_of(full_model_config(6))["after_plan_head"] == 0
    assert not ablate(config, "no_controls").uses_after_plan_head  # no plans, no end of the plans
    assert not dataclasses.replace(config, layout="joint", history_s=0).uses_after_plan_head
    with pytest.raises(ConfigError, match="after_plan_head"):
        full_model_config(6, after_plan_head=-1)
    with pytest.raises(ValueError, match="reads a per-robot context"):
        AfterPlanHead(4, 3, 0.0, 60.0)(torch.zeros(1, 1, 3, 3), torch.ones(1, 1, 3), 1.0, None)
