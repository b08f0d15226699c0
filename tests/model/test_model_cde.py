"""The latent CDE and its solver against exact solutions; gradients reach every parameter."""

import pytest
import torch
from torch import nn

from pincode.core.stats import NormStats
from pincode.model.config import ModelConfig
from pincode.model.control_path import ControlPath
from pincode.model.pincode_model import PINCoDE
from pincode.model.solver import TorchcdeRK4
from pincode.model.vector_field import BoundField, VectorField

STATS = NormStats(x_mean=10.0, y_mean=5.0, pos_std=8.0, v_std=0.5, omega_std=0.2)


def test_zero_vector_field_keeps_the_state():
    field = VectorField(latent=4, channels=3, hidden=8, hidden_layers=2, zero_init=True)
    z0 = torch.randn(2, 5, 4)
    path = ControlPath(torch.randn(2, 5, 7, 3).cumsum(2), torch.arange(7.0))
    z = TorchcdeRK4(1.0).integrate(BoundField(field, None), z0, path)
    assert z.shape == (2, 5, 7, 4)
    assert torch.equal(z, z0.unsqueeze(2).expand_as(z))


class Identity(nn.Module):
    """dz = dX (latent size = channels): the exact solution is z(t) = z0 + X(t) - X(0)."""

    def forward(self, t, z):
        return torch.eye(z.shape[-1]).expand(*z.shape, z.shape[-1])


@pytest.mark.parametrize("step_s", [1.0, 0.5])
def test_rk4_on_the_spline_is_exact_for_dz_equal_dx(step_s):
    # The Hermite spline is cubic in t on each piece and RK4 integrates cubics exactly.
    values = torch.randn(3, 9, 2).cumsum(1)
    times = torch.arange(9.0) * 2.0
    z0 = torch.randn(3, 2)
    z = TorchcdeRK4(step_s).integrate(Identity(), z0, ControlPath(values, times))
    assert torch.allclose(z, z0.unsqueeze(1) + values - values[:, :1], atol=1e-5)


def test_zero_field_model_forecasts_a_standing_robot_at_its_decoded_initial_pose():
    model = PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8, zero_init_field=True), STATS)
    initial = torch.randn(2, 3, 3)
    out = model.forecast(initial, torch.rand(2, 3, 6, 2), 1.0)
    assert torch.allclose(out, out[:, :, :1].expand_as(out))


@pytest.mark.parametrize("kw", [{"layout": "joint", "n_robots": 3}, {"layout": "per_robot", "interaction": True}])
def test_gradients_reach_every_parameter(kw):
    torch.manual_seed(0)
    model = PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8, ae_layers=3, field_hidden_layers=2, **kw), STATS)
    out = model.forecast(torch.randn(2, 3, 3) * 5, torch.rand(2, 3, 6, 2), 1.0)
    out[..., :2].pow(2).mean().backward()
    for name, p in model.named_parameters():
        assert p.grad is not None, name
        assert p.grad.abs().sum() > 0, name


def test_frozen_autoencoder_gets_no_gradient():
    model = PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8), STATS)
    model.freeze_autoencoder()
    model.forecast(torch.randn(2, 3, 3), torch.rand(2, 3, 4, 2), 1.0).sum().backward()
    assert all(p.grad is None for p in model.autoencoder.parameters())
    assert all(p.grad is not None for p in model.vector_field.parameters())


def test_unicycle_prior_with_zero_residual_is_the_unicycle():
    from pincode.core.unicycle import integrate_unicycle

    model = PINCoDE(
        ModelConfig(
            ae_hidden=8,
            field_hidden=8,
            latent_per_robot=4,
            ae_skip=True,
            zero_init_field=True,
            unicycle_prior=True,
            step_s=0.25,
        ),
        STATS,
    )
    initial = torch.tensor([[[3.0, 4.0, 0.5], [-2.0, 1.0, -3.0]]])
    controls = torch.tensor([1.0, 0.3]).expand(1, 2, 21, 2)  # constant: an exact arc
    out = model.forecast(initial, controls, 1.0)
    assert torch.allclose(out, integrate_unicycle(initial, controls, 1.0), atol=1e-4)


def test_joint_fleet_prior_with_zero_residual_is_every_robots_unicycle():
    from pincode.core.unicycle import integrate_unicycle

    model = PINCoDE(
        ModelConfig(
            layout="joint",
            n_robots=3,
            ae_hidden=8,
            field_hidden=8,
            latent_per_robot=4,
            ae_skip=True,
            zero_init_field=True,
            joint_unicycle_prior=True,
            step_s=0.25,
        ),
        STATS,
    )
    initial = torch.tensor([[[3.0, 4.0, 0.5], [-2.0, 1.0, -3.0], [12.0, 7.0, 1.5]]])
    # each robot its own arc: robot i must follow its own channels only (the block-diagonal prior)
    controls = torch.tensor([[1.0, 0.3], [0.5, -0.6], [0.0, 0.4]]).view(1, 3, 1, 2).expand(1, 3, 21, 2)
    out = model.forecast(initial, controls, 1.0)
    assert torch.allclose(out, integrate_unicycle(initial, controls, 1.0), atol=1e-4)


def test_fleet_unicycle_field_is_block_diagonal_in_the_joint_channel_order():
    from pincode.model.vector_field import fleet_unicycle_field, unicycle_field

    z = torch.randn(5, 3 * 4)
    field = fleet_unicycle_field(z, 3)
    assert field.shape == (5, 12, 7)
    for i in range(3):
        block = unicycle_field(z[:, 4 * i : 4 * i + 4])  # (5, 4, 3) over (t, D_i/s, Theta_i)
        rows = field[:, 4 * i : 4 * i + 4]
        assert torch.equal(rows[..., [0, 1 + 2 * i, 2 + 2 * i]], block)
        others = [c for c in range(7) if c not in (0, 1 + 2 * i, 2 + 2 * i)]
        assert torch.count_nonzero(rows[..., others]) == 0


def test_unicycle_prior_needs_the_feature_latent():
    from pincode.core.errors import ConfigError

    with pytest.raises(ConfigError, match="unicycle_prior"):
        ModelConfig(unicycle_prior=True, latent_per_robot=3, ae_skip=True)
    with pytest.raises(ConfigError, match="unicycle_prior"):
        ModelConfig(unicycle_prior=True, latent_per_robot=4, ae_skip=False)
    # one profile serves every layout and ablation: the prior is simply off where it does not apply
    assert not ModelConfig(layout="joint", unicycle_prior=True, latent_per_robot=4, ae_skip=True).uses_unicycle_prior
    assert not ModelConfig(controls=False, unicycle_prior=True, latent_per_robot=4, ae_skip=True).uses_unicycle_prior
    with pytest.raises(ConfigError, match="joint_unicycle_prior"):
        ModelConfig(layout="joint", joint_unicycle_prior=True, latent_per_robot=3, ae_skip=True)
    assert not ModelConfig(
        layout="per_robot", joint_unicycle_prior=True, latent_per_robot=4, ae_skip=True
    ).uses_joint_unicycle_prior
    assert ModelConfig(
        layout="joint", joint_unicycle_prior=True, latent_per_robot=4, ae_skip=True
    ).uses_joint_unicycle_prior
