"""The idle channel: the time after the controls' last motion, its own path channel and field input."""

import dataclasses

import torch

from pincode.core.stats import NormStats
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.control_path import control_path, idle_after_motion, path_channels
from pincode.model.field_product import FieldProduct
from pincode.model.fused_field import fused_applies
from pincode.model.pincode_model import PINCoDE
from pincode.model.vector_field import PathFeatures, unicycle_field
from tests.model.synthetic_history import full_model_config

STATS = NormStats(x_mean=10.0, y_mean=5.0, pos_std=8.0, v_std=0.5, omega_std=0.2)
IDLE = full_model_config(6, idle_channel=True)


def _randomised(model: PINCoDE) -> PINCoDE:
    """``model`` with every weight random (a trained one), so that every input reaches the forecast."""
    torch.manual_seed(0)
    with torch.no_grad():
        for p in model.parameters():
            p.copy_(torch.randn_like(p) * 0.3)
    return model.eval()


def test_idle_marks_the_samples_after_the_last_motion():
    controls = torch.zeros(1, 3, 6, 2)
    controls[0, 0, 1, 0] = 0.5  # moves at 1 s only
    controls[0, 1, 4, 1] = -0.2  # turns on the spot at 4 s
    # robot 2 never moves
    assert idle_after_motion(controls)[0].tolist() == [
        [0.0, 0.0, 1.0, 1.0, 1.0, 1.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        [1.0] * 6,
    ]
    controls[0, 0, 2, 0] = 1e-4  # a reading below the rest threshold is rest
    assert idle_after_motion(controls)[0, 0, 2] == 1.0


def test_the_idle_channel_counts_the_time_after_the_last_motion():
    controls = torch.zeros(1, 1, 5, 2)
    controls[0, 0, :2, 0] = 1.0
    idle = idle_after_motion(controls)
    path = control_path(controls, 2.0, STATS, 4.0, joint=False, idle=idle)
    assert path.values.shape == (1, 1, 5, 4) and path_channels(1, False, True, idle=True) == 4
    # idle from the third sample: half of the step 1 -> 2 (trapezoid), then whole steps of 2 s / 4 s
    assert torch.allclose(path.values[0, 0, :, 3], torch.tensor([0.0, 0.0, 0.25, 0.75, 1.25]))
    assert torch.equal(path.values[..., :3], control_path(controls, 2.0, STATS, 4.0, joint=False).values)


def test_the_unicycle_prior_leaves_the_idle_column_to_the_learnt_field():
    z = torch.tensor([[0.1, -0.2, 0.6, 0.8]])
    four = unicycle_field(z, 4)
    assert four.shape == (1, 4, 4) and torch.equal(four[..., :3], unicycle_field(z)) and four[..., 3].abs().max() == 0


def test_the_field_reads_the_idle_rate_and_a_model_with_it_runs_the_autograd_product():
    features = PathFeatures(torch.zeros(1, 2), 8.0, 0.5, 0.2, idle_gain=60.0)
    dx = torch.tensor([[[1 / 60, 0.0, 0.0, 1 / 60], [1 / 60, 0.1, 0.0, 0.0]]])
    out = features.at_controls(dx, torch.tensor([[[0.0, 0.0, 1.0, 0.0]] * 2]))
    assert out.shape == (1, 2, 7) and torch.allclose(out[..., -1], torch.tensor([[1.0, 0.0]]))
    model = PINCoDE(dataclasses.replace(IDLE, solver="fixed_rk4"), STATS)
    assert model.vector_field.channels == 4 and model.vector_field.extra_features == 7 + 4
    assert not fused_applies(model.vector_field, features)
    assert not FieldProduct(model.vector_field, features, None).fused


def test_a_stop_that_ends_the_known_plans_is_forecast_apart_from_a_planned_stop():
    """The same reference up to 7 s, at rest from 4 s: in one the robot moves again at 9 s (a planned stop),
    in the other nothing is known after 4 s. Without the idle channel both forecasts agree up to the step
    that holds 9 s; with it they differ from the first idle step on, and both solvers agree."""
    stopped = torch.zeros(1, 2, 11, 2)
    stopped[:, :, :4, 0] = 0.8
    planned = stopped.clone()
    planned[:, :, 9:, 0] = 0.8
    pose, history = torch.zeros(1, 2, 3), torch.randn(1, 2, 6, 5) * 0.1
    without = _randomised(PINCoDE(full_model_config(6), STATS))
    with torch.no_grad():
        a, b = without.forecast(pose, stopped, 1.0, history), without.forecast(pose, planned, 1.0, history)
    assert torch.equal(a[:, :, :9], b[:, :, :9])
    forecasts = {}
    for solver in ("torchcde", "fixed_rk4"):
        model = _randomised(PINCoDE(dataclasses.replace(IDLE, solver=solver), STATS))
        with torch.no_grad():
            a, b = model.forecast(pose, stopped, 1.0, history), model.forecast(pose, planned, 1.0, history)
        assert torch.equal(a[:, :, :4], b[:, :, :4])  # before the plans differ
        assert (a[:, :, 5:9] - b[:, :, 5:9]).abs().max() > 1e-4
        forecasts[solver] = a
    assert torch.allclose(forecasts["torchcde"], forecasts["fixed_rk4"], atol=1e-4)


def test_a_model_with_the_idle_channel_round_trips_through_its_artifact(tmp_path):
    model = _randomised(PINCoDE(IDLE, STATS))
    loaded = load_artifact(save_artifact(model, tmp_path / "m"))
    assert loaded.config.idle_channel and loaded.config.uses_idle_channel
    pose, controls, history = torch.randn(2, 3, 3), torch.rand(2, 3, 9, 2), torch.randn(2, 3, 6, 5) * 0.1
    controls[:, :, 5:] = 0.0
    with torch.no_grad():
        assert torch.equal(loaded.forecast(pose, controls, 1.0, history), model.forecast(pose, controls, 1.0, history))


def test_the_joint_layout_ignores_the_idle_channel():
    cfg = dataclasses.replace(IDLE, layout="joint", history_s=0, n_robots=2, unicycle_prior=False)
    assert not cfg.uses_idle_channel
    assert PINCoDE(cfg, STATS).vector_field.channels == 1 + 2 * 2
