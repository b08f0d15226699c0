"""The hand-written fixed-grid RK4 gives torchcde's numbers: forecasts, losses and gradients within 1e-5."""

import pytest
import torch

from pincode.bench.inference import BENCH_STATS, synthetic_inputs
from pincode.model.config import ModelConfig
from pincode.model.fixed_rk4 import FixedRK4, rk4_grid, stage_times
from pincode.model.history import standing_history
from pincode.model.losses import weights_of
from pincode.model.pincode_model import PINCoDE
from pincode.model.solver import TorchcdeRK4
from pincode.train.objectives import ForecastObjective

DEMO_LIKE = dict(
    layout="per_robot",
    n_robots=3,
    latent_per_robot=4,
    ae_hidden=16,
    ae_layers=3,
    ae_skip=True,
    field_hidden=16,
    field_hidden_layers=2,
    step_s=0.5,
    unicycle_prior=True,
    zero_init_field=False,
)


def _pair(config: ModelConfig):
    torch.manual_seed(0)
    plain = PINCoDE(config, BENCH_STATS, solver=TorchcdeRK4(config.step_s))
    fixed = PINCoDE(config, BENCH_STATS, solver=FixedRK4(config.step_s))
    fixed.load_state_dict(plain.state_dict())
    return plain, fixed


def _grads(model, loss):
    model.zero_grad()
    loss.backward()
    return {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"field_inputs": "latent_controls", "pred_loss": "distance", "physics_rule": "trapezoid"},
        {"step_s": 1.0, "interaction": True},
        {"layout": "joint", "latent_per_robot": 3, "unicycle_prior": False},
        {"layout": "joint", "latent_per_robot": 4, "unicycle_prior": False, "joint_unicycle_prior": True},
        {
            "field_inputs": "latent_controls",
            "step_s": 1.0,
            "history_s": 12,
            "history_correction": True,
            "history_calibration": True,
        },
    ],
    ids=["per_robot", "latent_controls", "interaction", "joint", "joint_prior", "demo_history"],
)
def test_same_forecast_loss_and_gradients_as_torchcde(overrides):
    config = ModelConfig(**{**DEMO_LIKE, **overrides})
    plain, fixed = _pair(config)
    pose0, controls, truth = synthetic_inputs(4, config.n_robots, 20, seed=1)
    past = {}
    if config.history_s:  # a logged past: the robots wandering near their start, some seconds not logged
        torch.manual_seed(2)
        history = standing_history(plain, pose0)["history"] + 0.05 * torch.randn(4, config.n_robots, 12, 5)
        history[0, 1, :4] = float("nan")
        past = {"history": history}
    a, b = plain.forecast(pose0, controls, 1.0, **past), fixed.forecast(pose0, controls, 1.0, **past)
    assert a.shape == b.shape == (4, config.n_robots, 21, 3)
    torch.testing.assert_close(b, a, rtol=1e-5, atol=1e-5)
    la = ForecastObjective(plain, weights_of(config))(truth, controls, 1.0, **past)["loss"]
    lb = ForecastObjective(fixed, weights_of(config))(truth, controls, 1.0, **past)["loss"]
    torch.testing.assert_close(lb, la, rtol=1e-5, atol=1e-6)
    ga, gb = _grads(plain, la), _grads(fixed, lb)
    assert ga.keys() == gb.keys() and len(ga) > 0
    for name in ga:
        torch.testing.assert_close(gb[name], ga[name], rtol=1e-4, atol=1e-5, msg=name)


def test_grid_and_stage_times_are_torchdiffeq_s():
    grid = rk4_grid(torch.arange(5, dtype=torch.float32), 0.5)
    assert grid.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
    times = stage_times(grid)
    assert times.shape == (8, 4) and times[0].tolist() == pytest.approx([0.0, 1 / 6, 1 / 3, 0.5])


def test_a_knot_off_the_grid_is_refused():
    config = ModelConfig(**{**DEMO_LIKE, "step_s": 0.7})
    model = PINCoDE(config, BENCH_STATS, solver=FixedRK4(0.7))
    pose0, controls, _ = synthetic_inputs(1, config.n_robots, 5)
    with pytest.raises(ValueError, match="knot on the RK4 grid"):
        model.forecast(pose0, controls, 1.0)
