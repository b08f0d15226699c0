"""Learned baselines: contract shapes, causality, parameter matching, safetensors round trip, learning."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from pincode.baselines.artifact import is_baseline_artifact, load_baseline, save_baseline
from pincode.baselines.registry import LEARNED, build_learned, parse_baselines
from pincode.baselines.sizing import count_parameters, match_width
from pincode.baselines.spec import NetSpec
from pincode.core.errors import ConfigError, DataError
from pincode.core.stats import NormStats
from pincode.core.unicycle import integrate_unicycle


def _inputs(batch=3, robots=4, steps=13, seed=0):
    g = torch.Generator().manual_seed(seed)
    init = torch.randn(batch, robots, 3, generator=g) * torch.tensor([10.0, 10.0, 2.0])
    controls = torch.rand(batch, robots, steps, 2, generator=g) * torch.tensor([1.5, 0.6]) - torch.tensor([0.0, 0.3])
    return init, controls


def _spec(name, **kw):
    base = dict(
        name=name,
        width=16,
        layers=3 if name == "tcn" else 2,
        heads=4,
        scales=NormStats(x_mean=1.0, y_mean=-2.0, pos_std=10.0, v_std=0.7, omega_std=0.3),
    )
    base.update(kw)
    return NetSpec(**base)


def _perturb(model, seed=1):
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.1 * torch.randn(p.shape, generator=g))
    return model


@pytest.mark.parametrize("name", LEARNED)
@pytest.mark.parametrize("residual", ["increments", "unicycle"])
def test_untrained_model_predicts_its_base_trajectory(name, residual):
    init, controls = _inputs()
    poses = build_learned(_spec(name, residual=residual)).forecast(init, controls, 1.0)
    assert poses.shape == (3, 4, 13, 3)
    if residual == "increments":  # zero head: standing still
        assert torch.allclose(poses[..., :2], init[:, :, None, :2].expand_as(poses[..., :2]))
    else:  # zero head: the unicycle
        assert torch.allclose(poses, integrate_unicycle(init, controls, 1.0), atol=1e-5)


@pytest.mark.parametrize("name", ["gru", "lstm", "tcn"])
def test_causal_baselines_forecast_a_prefix_as_the_prefix_of_the_forecast(name):
    model = _perturb(build_learned(_spec(name)))
    init, controls = _inputs()
    full = model.forecast(init, controls, 1.0)
    short = model.forecast(init, controls[:, :, :6], 1.0)
    assert torch.allclose(full[:, :, :6], short, atol=1e-5)
    assert not torch.allclose(full[:, :, 1], init[:, :, None].expand_as(full)[:, :, 1])


def test_transformer_decodes_autoregressively_and_sees_the_whole_control_sequence():
    model = _perturb(build_learned(_spec("transformer")))
    init, controls = _inputs()
    later = controls.clone()
    later[:, :, -1] += 1.0  # change only the last control
    a, b = model.forecast(init, controls, 1.0), model.forecast(init, later, 1.0)
    assert not torch.allclose(a[:, :, 1], b[:, :, 1])  # the encoder attends to the future controls


@pytest.mark.parametrize("name", LEARNED)
def test_per_robot_layout_is_permutation_equivariant_and_joint_layout_needs_its_robot_count(name):
    model = _perturb(build_learned(_spec(name)))
    init, controls = _inputs()
    perm = torch.tensor([2, 0, 3, 1])
    a = model.forecast(init, controls, 1.0)[:, perm]
    b = model.forecast(init[:, perm], controls[:, perm], 1.0)
    assert torch.allclose(a, b, atol=1e-5)
    joint = build_learned(_spec(name, layout="joint", robots=4))
    assert joint.forecast(init, controls, 1.0).shape == (3, 4, 13, 3)
    with pytest.raises(DataError, match="built for 4 robots, got 3"):
        joint.forecast(init[:, :3], controls[:, :3], 1.0)


@pytest.mark.parametrize("name", LEARNED)
@pytest.mark.parametrize("target", [30_000, 300_000])
def test_parameter_counts_match_the_target_within_a_few_percent(name, target):
    spec = match_width(_spec(name), target, tolerance=0.03)
    n = count_parameters(build_learned(spec))
    assert abs(n - target) / target < 0.03, (spec.width, n)


def test_impossible_parameter_target_is_a_clear_error():
    with pytest.raises(ConfigError, match="from the target 10"):
        match_width(_spec("lstm"), 10, tolerance=0.01)


@pytest.mark.parametrize("name", LEARNED)
def test_artifact_round_trip_uses_safetensors_and_reproduces_forecasts(tmp_path, name):
    model = _perturb(build_learned(_spec(name))).eval()
    folder = save_baseline(model, tmp_path / name, trained={"epochs": 1})
    assert sorted(p.name for p in folder.iterdir()) == ["config.json", "weights.safetensors"]
    assert is_baseline_artifact(folder)
    meta = json.loads((folder / "config.json").read_text())
    assert meta["params"] == count_parameters(model) and meta["trained"] == {"epochs": 1}
    loaded = load_baseline(folder)
    init, controls = _inputs()
    with torch.no_grad():
        assert torch.equal(model.forecast(init, controls, 1.0), loaded.forecast(init, controls, 1.0))


def test_artifact_with_mismatched_weights_is_refused(tmp_path):
    folder = save_baseline(build_learned(_spec("gru")), tmp_path / "gru")
    meta = json.loads((folder / "config.json").read_text())
    meta["spec"]["width"] = 17
    (folder / "config.json").write_text(json.dumps(meta))
    with pytest.raises(DataError, match="weights do not match"):
        load_baseline(folder)


def test_parse_baselines():
    assert parse_baselines("all")[:4] == (
        "unicycle",
        "calibrated_unicycle",
        "calibrated_unicycle_per_robot",
        "constant_velocity",
    )
    assert parse_baselines("tcn,cv") == ("constant_velocity", "tcn")
    with pytest.raises(ConfigError, match="unknown baseline 'rnn'"):
        parse_baselines("gru,rnn")


@pytest.mark.parametrize("name", LEARNED)
def test_a_few_steps_of_training_reduce_the_error_on_circles(name):
    torch.manual_seed(0)
    model = build_learned(dataclasses.replace(_spec(name), scales=NormStats(v_std=1.0, omega_std=0.2)))
    init, controls = _inputs(batch=8, robots=2, steps=9, seed=3)
    truth = integrate_unicycle(init, controls, 1.0)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    losses = []
    for _ in range(40):
        loss = ((model.forecast(init, controls, 1.0)[..., :2] - truth[..., :2]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.3 * losses[0]


def test_transformer_training_pass_gives_the_autoregressive_forecast():
    model = _perturb(build_learned(_spec("transformer")))
    init, controls = _inputs()
    with torch.no_grad():
        decoded = model.forecast(init, controls, 1.0)
    parallel = model.forecast(init, controls, 1.0)  # gradients on: parallel causal pass
    assert parallel.requires_grad
    assert torch.allclose(decoded, parallel, atol=1e-5)
