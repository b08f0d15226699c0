"""The ablations switch off exactly what they name (paper Table II), and their names follow."""

import dataclasses
import math

import pytest
import torch

from pincode.core.errors import ConfigError
from pincode.core.stats import NormStats
from pincode.model.ablations import ablate, applicable_ablations, uses_prior
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE

BASE = ModelConfig(
    layout="per_robot",
    latent_per_robot=4,
    ae_skip=True,
    ae_hidden=8,
    ae_layers=2,
    field_hidden=8,
    field_hidden_layers=1,
    unicycle_prior=True,
    w_uni=10.0,
    w_acc=10.0,
)


def test_no_physics_has_no_physics_losses_and_no_prior():
    cfg = ablate(BASE, "no_physics")
    assert (cfg.w_uni, cfg.w_acc, cfg.w_pred) == (0.0, 0.0, BASE.w_pred)
    assert not uses_prior(cfg) and cfg.controls
    assert cfg.name == "pincode_no_physics"
    # the rest of the architecture is the model's own
    assert dataclasses.replace(cfg, w_uni=BASE.w_uni, w_acc=BASE.w_acc, unicycle_prior=True, ablation="") == BASE


def test_no_prior_keeps_the_losses_and_removes_the_prior_from_the_built_model():
    cfg = ablate(BASE, "no_prior")
    assert (cfg.w_uni, cfg.w_acc) == (BASE.w_uni, BASE.w_acc) and not uses_prior(cfg)
    assert cfg.name == "pincode_no_prior"
    stats = NormStats()
    with_prior, without = PINCoDE(BASE, stats), PINCoDE(cfg, stats)
    assert with_prior.config.uses_unicycle_prior and not without.config.uses_unicycle_prior
    # with a zeroed learnt field the model with the prior still turns with omega; the ablation does not move
    for model in (with_prior, without):
        for p in model.vector_field.parameters():
            torch.nn.init.zeros_(p)
    pose = torch.zeros(1, 1, 3)
    controls = torch.tensor([[1.0, 0.5]]).expand(1, 1, 11, 2).contiguous()
    moved = with_prior.forecast(pose, controls, 1.0)
    still = without.forecast(pose, controls, 1.0)
    chord = 2 * 2.0 * math.sin(5.0 / 2)  # 10 s on a circle of radius v / omega = 2 m: 5 rad of arc
    assert moved[0, 0, -1, :2].norm().item() == pytest.approx(chord, abs=0.05)
    assert still[0, 0, -1, :2].norm() < 1e-3


def test_no_controls_drops_the_control_path_and_names_itself():
    cfg = ablate(BASE, "no_controls")
    assert not cfg.controls and cfg.name == "node_no_controls" and not uses_prior(cfg)


def test_applicable_ablations_and_refusals():
    assert applicable_ablations(BASE) == ("no_physics", "no_prior", "no_controls", "no_controls_no_physics")
    plain = dataclasses.replace(BASE, unicycle_prior=False)
    assert applicable_ablations(plain) == ("no_physics", "no_controls", "no_controls_no_physics")
    with pytest.raises(ConfigError, match="no unicycle prior"):
        ablate(plain, "no_prior")
    with pytest.raises(ConfigError, match="unknown ablation"):
        ablate(BASE, "no_magic")
    with pytest.raises(ConfigError, match="itself the ablation"):
        ablate(ablate(BASE, "no_physics"), "no_controls")
    with pytest.raises(ConfigError, match="no_physics: needs"):
        dataclasses.replace(BASE, ablation="no_physics")  # the prior and the losses still on
