"""Shapes of every layout over random batch / robot / time sizes, and input checks."""

import random

import pytest
import torch

from pincode.core.errors import DataError
from pincode.core.stats import NormStats
from pincode.model.config import ModelConfig
from pincode.model.control_path import control_path
from pincode.model.pincode_model import PINCoDE

STATS = NormStats(x_mean=10.0, y_mean=5.0, pos_std=8.0, v_std=0.5, omega_std=0.2)


def tiny(**kw) -> ModelConfig:
    return ModelConfig(**{"ae_hidden": 8, "field_hidden": 8, "ae_layers": 3, "field_hidden_layers": 1, **kw})


@pytest.mark.parametrize(
    "kw",
    [
        {"layout": "per_robot", "latent_per_robot": 4},
        {"layout": "per_robot", "interaction": True, "interaction_features": 3},
        {"layout": "per_robot", "controls": False},
    ],
)
def test_per_robot_any_batch_robots_time(kw):
    rng = random.Random(0)
    model = PINCoDE(tiny(**kw), STATS)
    for _ in range(3):
        b, r, t = rng.randint(1, 4), rng.randint(1, 6), rng.randint(2, 9)
        out = model.forecast(torch.randn(b, r, 3), torch.randn(b, r, t, 2), 1.0)
        assert out.shape == (b, r, t, 3)
        assert torch.isfinite(out).all()
        assert (out[..., 2].abs() <= torch.pi + 1e-6).all()


@pytest.mark.parametrize("controls", [True, False])
def test_joint_shapes_and_fixed_fleet_size(controls):
    rng = random.Random(1)
    model = PINCoDE(tiny(layout="joint", n_robots=3, controls=controls), STATS)
    assert model.config.latent_size == 9
    for _ in range(3):
        b, t = rng.randint(1, 4), rng.randint(2, 9)
        assert model.forecast(torch.randn(b, 3, 3), torch.randn(b, 3, t, 2), 1.0).shape == (b, 3, t, 3)
    with pytest.raises(DataError, match="built for 3 robots"):
        model.forecast(torch.randn(2, 4, 3), torch.randn(2, 4, 5, 2), 1.0)


def test_control_path_channels_and_values():
    controls = torch.tensor([[[[1.0, 0.2], [0.5, 0.0], [0.0, -0.2]]]])  # (1, 1, 3, 2)
    per = control_path(controls, 2.0, STATS, time_scale_s=4.0, joint=False)
    assert per.values.shape == (1, 1, 3, 3)
    assert torch.allclose(per.times, torch.tensor([0.0, 2.0, 4.0]))
    # t / 4; trapezoidal cumsum(v dt) / pos_std (X_0 = 0); cumsum(omega dt) in rad
    expected = torch.tensor([[0.0, 0.0, 0.0], [0.5, 1.5 / 8.0, 0.2], [1.0, 2.0 / 8.0, 0.0]])
    assert torch.allclose(per.values[0, 0], expected)
    joint = control_path(controls.expand(1, 2, 3, 2), 2.0, STATS, 4.0, joint=True)
    assert joint.values.shape == (1, 3, 5)
    assert control_path(controls, 1.0, STATS, 4.0, joint=True, use_controls=False).values.shape == (1, 3, 1)


def test_bad_inputs_are_named():
    model = PINCoDE(tiny(), STATS)
    with pytest.raises(DataError, match="initial_pose"):
        model.forecast(torch.randn(2, 3), torch.randn(2, 3, 5, 2), 1.0)
    with pytest.raises(DataError, match="do not match"):
        model.forecast(torch.randn(2, 3, 3), torch.randn(2, 4, 5, 2), 1.0)


def test_paper_size_vector_field_has_1_1_million_parameters():
    model = PINCoDE(ModelConfig(layout="joint", n_robots=10), STATS)
    assert model.config.latent_size == 30
    assert 1_100_000 <= model.n_parameters("vector_field") <= 1_150_000


def test_config_validation_names_the_field():
    from pincode.core.errors import ConfigError

    with pytest.raises(ConfigError, match="layout"):
        ModelConfig(layout="both")
    with pytest.raises(ConfigError, match="interaction"):
        ModelConfig(layout="joint", interaction=True)
    with pytest.raises(ConfigError, match="w_uni"):
        ModelConfig(w_uni=-1)
    assert ModelConfig(controls=False).name == "node_no_controls"
    assert ModelConfig(w_uni=0, w_acc=0).name == "pincode_no_physics"
