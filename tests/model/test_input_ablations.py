"""The ablations of PINCoDE's inputs (issue 28) and the paper's row without controls and physics: each
switches off exactly what it names, builds, and trains 2 steps through ``train_ablations`` beside a run."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from pincode.core.errors import ConfigError
from pincode.core.stats import NormStats
from pincode.model.ablations import ablate, applicable_ablations, inputs_of
from pincode.model.artifact import load_artifact
from pincode.model.pincode_model import PINCoDE
from pincode.model.vector_field import PathFeatures
from pincode.train.config import Schedule, TrainConfig
from pincode.train.stage_config import StageConfig
from pincode.train.stages import train_autoencoder
from tests.model.synthetic_history import full_model_config, write_history_dataset

H = 10
STATS = NormStats(x_mean=1.0, y_mean=-2.0, pos_std=5.0, v_std=0.5, omega_std=0.3, phi=0.4)
FULL = full_model_config(H, w_uni=1.0, w_acc=1.0)
NEW = ("no_controls_no_physics", "no_history", "no_calibration", "no_heading")


def test_every_input_ablation_applies_to_the_full_model_and_only_where_the_input_exists():
    assert applicable_ablations(FULL) == (
        "no_physics",
        "no_prior",
        "no_controls",
        "no_controls_no_physics",
        "no_history",
        "no_calibration",
        "no_heading",
    )
    bare = dataclasses.replace(FULL, history_s=0, field_inputs="latent")
    assert applicable_ablations(bare) == ("no_physics", "no_prior", "no_controls", "no_controls_no_physics")
    for name, match in (("no_history", "no history encoder"), ("no_calibration", "no online calibration")):
        with pytest.raises(ConfigError, match=match):
            ablate(bare, name)
    with pytest.raises(ConfigError, match="no heading features"):
        ablate(bare, "no_heading")
    with pytest.raises(ConfigError, match="no_history: needs history_s = 0"):
        dataclasses.replace(FULL, ablation="no_history")  # a name that does not match its switches


def test_each_ablation_switches_off_exactly_what_it_names():
    full = inputs_of(FULL)
    assert full == {
        "controls": True,
        "physics": True,
        "prior": True,
        "history_s": H,
        "calibration": True,
        "calibrates_controls": True,
        "correction": True,
        "heading": True,
        "reader": 0,
        "idle": False,
        "plan_context": False,
        "site_position": False,
        "after_plan_head": 0,
    }
    # the known stage's model keeps the fit as context but leaves the plans' references as planned
    known = inputs_of(dataclasses.replace(FULL, calibrate_controls=False))
    assert {k for k in full if known[k] != full[k]} == {"calibrates_controls"}
    changed = {}
    for name in NEW:
        cfg = ablate(FULL, name)
        seen = inputs_of(cfg)
        changed[cfg.name] = {k for k in full if seen[k] != full[k]}
    assert changed == {
        "node_no_controls_no_physics": {"controls", "physics", "prior", "heading"},  # heading needs controls
        "pincode_no_history": {"history_s", "calibration", "calibrates_controls", "correction"},
        "pincode_no_calibration": {"calibration", "calibrates_controls"},
        "pincode_no_heading": {"heading"},
    }
    # the rest of the architecture is the model's own
    assert dataclasses.replace(ablate(FULL, "no_heading"), field_heading=True, ablation="") == FULL
    assert dataclasses.replace(ablate(FULL, "no_calibration"), history_calibration=True, ablation="") == FULL


def test_no_reader_applies_to_a_model_with_a_reader_and_removes_only_the_reader():
    read = dataclasses.replace(FULL, reference_reader=6)
    assert applicable_ablations(read)[-1] == "no_reader" and "no_reader" not in applicable_ablations(FULL)
    with pytest.raises(ConfigError, match="no reference reader to remove"):
        ablate(FULL, "no_reader")
    cfg = ablate(read, "no_reader")
    assert cfg.name == "pincode_no_reader" and dataclasses.replace(cfg, reference_reader=6, ablation="") == read
    seen, full = inputs_of(cfg), inputs_of(read)
    assert {k for k in full if seen[k] != full[k]} == {"reader"} and full["reader"] == 6
    with_reader, without = PINCoDE(read, STATS), PINCoDE(cfg, STATS)
    assert with_reader.reference_reader is not None and without.reference_reader is None
    assert (
        with_reader.n_parameters("active")
        > without.n_parameters("active")
        == PINCoDE(FULL, STATS).n_parameters("active")
    )


def test_the_built_ablations_lack_the_parts_they_name():
    models = {name: PINCoDE(ablate(FULL, name), STATS) for name in NEW}
    full = PINCoDE(FULL, STATS)
    assert full.history_s == H and full.history_encoder is not None and full.history_encoder.calibrate
    assert models["no_history"].history_encoder is None and models["no_history"].history_s == 0
    assert models["no_history"].n_parameters("history_encoder") == 0
    encoder = models["no_calibration"].history_encoder
    assert encoder is not None and not encoder.calibrate and encoder.correction is not None
    # the field reads 2 path features (the controls) instead of 6, beside the history context
    assert full.vector_field.extra_features == 6 + 4
    assert models["no_heading"].vector_field.extra_features == 2 + 4
    assert models["no_controls_no_physics"].vector_field.channels == 1  # time alone drives it
    assert full.n_parameters("active") == full.n_parameters("vector_field") + full.n_parameters("history_encoder")


def test_path_features_without_heading_are_the_controls_alone():
    theta0 = torch.tensor([[0.3, -1.2]])
    dx = torch.tensor([[[0.0, 0.4, 0.1], [0.0, -0.2, 0.05]]])
    z = torch.tensor([[[0.0, 0.0, 0.8, 0.6], [0.1, 0.0, 0.0, 1.0]]])
    with_heading = PathFeatures(theta0, 5.0, 0.5, 0.3).at_controls(dx, z)
    without = PathFeatures(theta0, 5.0, 0.5, 0.3, heading=False).at_controls(dx, z)
    assert with_heading.shape == (1, 2, 6) and without.shape == (1, 2, 2)
    assert torch.equal(without, with_heading[..., :2])


def test_no_heading_forecasts_the_same_with_either_solver_and_ignores_the_site_heading():
    """The fixed-RK4 backend's fused product assumes the heading features: without them it must take the
    autograd path (a wrong choice would mis-shape the first layer or read columns that are not there)."""
    cfg = ablate(dataclasses.replace(FULL, history_s=0), "no_heading")
    torch.manual_seed(0)
    fixed = PINCoDE(dataclasses.replace(cfg, solver="fixed_rk4"), STATS)
    for p in fixed.vector_field.parameters():
        torch.nn.init.normal_(p, std=0.3)
    reference = PINCoDE(cfg, STATS)
    reference.load_state_dict(fixed.state_dict())
    pose = torch.tensor([[[2.0, 1.0, 0.5], [-3.0, 4.0, -2.0]]])
    controls = torch.tensor([0.8, 0.2]).expand(1, 2, 9, 2).contiguous()
    a = fixed.forecast(pose, controls, 1.0)
    assert torch.allclose(a, reference.forecast(pose, controls, 1.0), atol=1e-5)
    turned = PINCoDE(cfg, dataclasses.replace(STATS, phi=-1.0))  # another site heading: no input changes
    turned.load_state_dict(fixed.state_dict())
    assert torch.allclose(turned.forecast(pose, controls, 1.0), reference.forecast(pose, controls, 1.0), atol=1e-5)
    with_heading = PINCoDE(dataclasses.replace(FULL, history_s=0), STATS)
    other = PINCoDE(dataclasses.replace(FULL, history_s=0), dataclasses.replace(STATS, phi=-1.0))
    for p in with_heading.vector_field.parameters():
        torch.nn.init.normal_(p, std=0.3)
    other.load_state_dict(with_heading.state_dict())
    assert not torch.allclose(with_heading.forecast(pose, controls, 1.0), other.forecast(pose, controls, 1.0))


def test_each_new_ablation_trains_two_steps_beside_a_run(tmp_path):
    from pincode.train.ablations import train_ablations

    dataset = write_history_dataset(tmp_path / "ds", n_train=8, n_val=4, n_robots=3, window_s=20, history_s=H)
    config = StageConfig(
        FULL,
        TrainConfig(
            horizon_s=10,
            ae_horizon_s=20,
            eval_every=1000,
            eval_windows=4,
            cde=Schedule(batch_size=4, epochs=1, max_steps=2),
            autoencoder=Schedule(batch_size=4, epochs=1, max_steps=2),
        ),
    )
    train_autoencoder(dataset, config, tmp_path / "run")
    results = train_ablations(dataset, config, tmp_path / "run", ablations=NEW)
    assert sorted(results) == sorted(NEW)
    for name, result in results.items():
        assert result.steps == 2, name
        model = load_artifact(tmp_path / "run" / "ablations" / name / "cde_10" / "model")
        assert model.name == ablate(FULL, name).name and model.config == dataclasses.replace(
            ablate(FULL, name), n_robots=model.config.n_robots
        )
        assert all(torch.isfinite(p).all() for p in model.parameters())


def test_the_plan_context_is_an_input_of_its_own_that_needs_the_controls():
    read = dataclasses.replace(FULL, plan_context=True)
    assert inputs_of(read)["plan_context"] is True and not inputs_of(FULL)["plan_context"]
    assert inputs_of(ablate(read, "no_controls"))["plan_context"] is False  # a plan's context is of its controls
    assert inputs_of(ablate(read, "no_history"))["plan_context"] is True
    where = dataclasses.replace(FULL, site_position=True)
    assert inputs_of(where)["site_position"] is True and not inputs_of(ablate(where, "no_controls"))["site_position"]
