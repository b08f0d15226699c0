"""The ``*_full`` learned baselines on PINCoDE's inputs (issue 28), parameter matching on every trainable
parameter, and the ``unicycle`` residual acting in pose space."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
import torch

from pincode.baselines.artifact import load_baseline, save_baseline
from pincode.baselines.config import BaselineConfig
from pincode.baselines.registry import LEARNED, build_learned, parse_baselines
from pincode.baselines.sizing import count_parameters
from pincode.baselines.spec import NetSpec
from pincode.core.errors import ConfigError, DataError
from pincode.core.stats import NormStats
from pincode.core.unicycle import integrate_unicycle
from pincode.model.history import history_needed_s
from pincode.model.pincode_model import PINCoDE
from pincode.train.baselines import BaselineTraining, baseline_spec, cde_active_parameters, train_baseline
from pincode.train.config import Schedule, TrainConfig
from tests.model.synthetic_history import full_model_config, write_history_dataset

H = 8
FULL = ("gru_full", "lstm_full", "tcn_full", "transformer_full")
SCALES = NormStats(x_mean=1.0, y_mean=-2.0, pos_std=10.0, v_std=0.7, omega_std=0.3, phi=0.3)
MODEL = full_model_config(H, field_hidden=24, field_hidden_layers=2)


def _spec(name, **kw):
    base = dict(name=name, width=16, layers=2, heads=4, scales=SCALES, residual="unicycle")
    if name.endswith("_full"):
        base.update(history_s=H, history_hidden=8, history_features=4)
        base.update(history_calibration=True, history_correction=True)
    base.update(kw)
    return NetSpec(**base)


def _perturb(model, seed=1):
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.1 * torch.randn(p.shape, generator=g))
    return model


def _inputs(batch=2, robots=3, steps=11, seed=0):
    g = torch.Generator().manual_seed(seed)
    init = torch.randn(batch, robots, 3, generator=g) * torch.tensor([10.0, 10.0, 2.0])
    controls = torch.rand(batch, robots, steps, 2, generator=g) * torch.tensor([1.5, 0.6]) - torch.tensor([0.0, 0.3])
    # each robot drove straight for H s before t = 0 with a 20 % speed error in its odometry
    t = torch.arange(-H, 0, dtype=torch.float32)
    heading = init[..., 2:3]
    x = init[..., 0:1] + 0.5 * t * torch.cos(heading)
    y = init[..., 1:2] + 0.5 * t * torch.sin(heading)
    history = torch.stack(
        (x, y, heading.expand_as(x), torch.full_like(x, 0.5 / 1.2), torch.zeros_like(x)), dim=-1
    )  # (B, R, H, 5)
    return init, controls, history


def test_the_full_baselines_are_registered_and_parsed():
    assert set(FULL) <= set(LEARNED) and set(FULL) <= set(parse_baselines("all"))
    assert parse_baselines("gru_full,unicycle") == ("unicycle", "gru_full")
    with pytest.raises(ConfigError, match="only a _full baseline reads history"):
        NetSpec(name="gru", width=8, history_s=H)


@pytest.mark.parametrize("name", FULL)
def test_forward_with_and_without_history(name):
    model = _perturb(build_learned(_spec(name))).eval()
    assert history_needed_s(model) == H  # the evaluation passes it the windows' history
    init, controls, history = _inputs()
    with torch.no_grad():
        seen = model.forecast(init, controls, 1.0, history=history)
        none = model.forecast(init, controls, 1.0)
        empty = model.forecast(init, controls, 1.0, history=torch.full_like(history, float("nan")))
    assert seen.shape == none.shape == (2, 3, 11, 3)
    assert torch.isfinite(seen).all() and torch.isfinite(none).all()
    assert torch.equal(seen[:, :, 0, :2], init[..., :2])
    assert torch.allclose(none, empty, atol=1e-6)  # no history is nothing logged
    assert not torch.allclose(seen, none, atol=1e-4)  # the history changes the forecast
    with pytest.raises(DataError, match=f">= {H}, 5"):
        model.forecast(init, controls, 1.0, history=history[:, :, : H - 1])


def test_the_online_calibration_corrects_the_controls_the_unicycle_integrates():
    """An untrained ``gru_full`` (zero head, no learnt correction yet) is the unicycle on the controls its
    history calibrates: the odometry said 0.5 / 1.2 m/s while the robot drove 0.5 m/s, so it slows down."""
    model = build_learned(_spec("gru_full")).eval()
    init, controls, history = _inputs()
    controls[:, :, 0] = torch.tensor([0.5 / 1.2, 0.0])  # t = 0 continues the logged past
    with torch.no_grad():
        calibrated = model.forecast(init, controls, 1.0, history=history)
        uncalibrated = model.forecast(init, controls, 1.0)
    assert torch.allclose(uncalibrated, integrate_unicycle(init, controls, 1.0), atol=1e-4)
    corrected, context = model.inputs.prepare(history, init, controls, 1.0)
    assert context is not None and context.shape == (2, 3, 4)
    assert torch.allclose(calibrated, integrate_unicycle(init, corrected, 1.0), atol=1e-4)
    # speed scale > 1 for every robot: the fit recovered (part of) the 1.2 odometry error
    scale = corrected[..., 1:, 0] / controls[..., 1:, 0]
    assert (scale > 1.05).all() and (scale < 1.25).all()


def test_heading_features_are_the_dead_reckoned_site_heading():
    model = build_learned(_spec("gru_full", history_s=0, history_calibration=False, history_correction=False))
    plain = build_learned(_spec("gru"))
    init, controls, _ = _inputs()
    init_f, steps = model.features(init, controls, 1.0)
    _, plain_steps = plain.features(init, controls, 1.0)
    assert init_f.shape == (6, 6) and steps.shape == (6, 10, 8) and plain_steps.shape == (6, 10, 4)
    assert torch.equal(steps[..., :4], plain_steps)
    omega = controls[..., 1]
    theta = init[..., 2:3] - SCALES.phi + torch.cumsum(0.5 * (omega[..., :-1] + omega[..., 1:]), dim=-1)
    start = torch.cat((init[..., 2:3] - SCALES.phi, theta[..., :-1]), dim=-1)
    mid = 0.5 * (start + theta)  # (B, R, T-1)
    expected = torch.stack((torch.cos(mid), torch.sin(mid), torch.cos(4 * mid), torch.sin(4 * mid)), dim=-1)
    assert torch.allclose(steps[..., 4:], expected.reshape(6, 10, 4), atol=1e-5)
    assert torch.allclose(init_f[:, 4], torch.cos(4 * (init[..., 2] - SCALES.phi)).reshape(6), atol=1e-5)


@pytest.mark.parametrize("name", ["gru", "gru_full", "tcn", "transformer_full"])
def test_a_heading_correction_moves_the_positions(name):
    """``unicycle`` residual: a constant heading correction of ``b`` per step must turn the path as a turn
    rate ``b / dt`` added to the controls would (the residual acts in pose space). Before issue 28 the
    correction changed only the output heading: the positions stayed the unicycle's."""
    model = build_learned(_spec(name, history_s=0, history_calibration=False, history_correction=False))
    b = 0.05  # rad per step
    with torch.no_grad():
        model.head.bias[2] = b / (SCALES.omega_std * 1.0)
    init = torch.tensor([[[0.0, 0.0, 0.4], [5.0, -3.0, -2.0]]])
    controls = torch.tensor([1.0, 0.1]).expand(1, 2, 21, 2).contiguous()
    with torch.no_grad():
        poses = model.forecast(init, controls, 1.0)
    base = integrate_unicycle(init, controls, 1.0)
    turned = integrate_unicycle(init, controls + torch.tensor([0.0, b]), 1.0)
    assert (poses[:, :, -1, :2] - base[:, :, -1, :2]).norm(dim=-1).min() > 1.0  # the positions moved
    assert torch.allclose(poses[..., :2], turned[..., :2], atol=0.02)  # as the turned unicycle's
    assert torch.allclose(torch.cos(poses[..., 2]), torch.cos(turned[..., 2]), atol=1e-4)


def test_the_target_counts_every_trainable_parameter_of_pincode():
    stats = NormStats(pos_std=10.0, v_std=0.7, omega_std=0.3)
    pincode = PINCoDE(MODEL, stats)
    target = cde_active_parameters(MODEL, 3, stats)
    assert pincode.history_encoder is not None
    assert target == pincode.n_parameters("vector_field") + pincode.n_parameters("history_encoder")
    assert target > pincode.n_parameters("vector_field")  # the encoder counts (it did not before issue 28)
    pincode.freeze_autoencoder()
    assert target == sum(p.numel() for p in pincode.parameters() if p.requires_grad)


@pytest.mark.parametrize("name", LEARNED)
def test_parameter_counts_on_all_parameters_are_within_tolerance_of_the_target(name):
    stats = NormStats(pos_std=10.0, v_std=0.7, omega_std=0.3)
    target = cde_active_parameters(MODEL, 3, stats)
    learned = BaselineConfig(layers=1, tcn_layers=2, param_tolerance=0.1, residual="unicycle")
    spec = baseline_spec(name, learned, 3, stats, target, MODEL)
    model = build_learned(spec)
    n = count_parameters(model)
    assert abs(n - target) <= 0.1 * target, (name, spec.width, n, target)
    encoder = model.inputs.history_encoder
    if name.endswith("_full"):  # PINCoDE's encoder, the same widths, counted in the match
        assert encoder is not None and spec.history_s == H and encoder.calibrate and encoder.correction is not None
        assert count_parameters(encoder) == PINCoDE(MODEL, stats).n_parameters("history_encoder")
        plain = build_learned(baseline_spec(name.removesuffix("_full"), learned, 3, stats, target, MODEL))
        # the encoder's parameters came out of the network's: the network alone is the smaller
        assert n - count_parameters(encoder) < count_parameters(plain) - 0.5 * count_parameters(encoder)
    else:
        assert encoder is None and spec.history_s == 0


@pytest.mark.parametrize("name", ["lstm_full", "transformer_full"])
def test_artifact_round_trip_keeps_the_encoder_and_its_prior(tmp_path, name):
    model = _perturb(build_learned(_spec(name))).eval()
    assert model.inputs.history_encoder is not None
    model.inputs.history_encoder.set_prior(0.9, 1.1, 0.01)
    folder = save_baseline(model, tmp_path / name)
    assert json.loads((folder / "config.json").read_text())["spec"]["history_s"] == H
    loaded = load_baseline(folder)
    assert history_needed_s(loaded) == H
    assert loaded.inputs.history_encoder is not None
    assert torch.allclose(loaded.inputs.history_encoder.prior, torch.tensor([0.9, 1.1, 0.01]))
    init, controls, history = _inputs()
    with torch.no_grad():
        assert torch.equal(model.forecast(init, controls, 1.0, history), loaded.forecast(init, controls, 1.0, history))


def test_train_baseline_full_reads_the_history_and_matches_all_parameters(tmp_path):
    dataset = write_history_dataset(tmp_path / "ds", n_train=8, n_val=4, n_robots=3, window_s=20, history_s=H)
    config = BaselineTraining(
        model=MODEL,
        train=TrainConfig(
            cde=Schedule(batch_size=4, epochs=1, max_steps=2), eval_every=2, horizon_s=10, eval_windows=4
        ),
        learned=BaselineConfig(layers=1, tcn_layers=2, param_tolerance=0.1, residual="unicycle"),
    )
    summary = train_baseline("gru_full", dataset, config, tmp_path / "baselines")
    assert summary["steps"] == 2 and summary["history_s"] == H and math.isfinite(summary["metrics"]["ade_m@10"])
    from pincode.data.loader import open_dataset

    assert summary["target_params"] == cde_active_parameters(MODEL, 3, open_dataset(dataset).stats)
    assert abs(summary["params"] - summary["target_params"]) <= 0.1 * summary["target_params"]
    model = load_baseline(tmp_path / "baselines" / "gru_full" / "model")
    assert model.inputs.history_encoder is not None
    prior = model.inputs.history_encoder.prior
    assert not torch.allclose(prior, torch.tensor([1.0, 1.0, 0.0]))  # the fleet's fit (0.8 speed gain), as PINCoDE's
    assert prior[0] == pytest.approx(0.8, abs=0.05)
    assert dataclasses.asdict(model.spec)["history_calibration"] is True
