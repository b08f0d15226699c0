"""The reference reader: identity at initialisation, reads ahead within its receptive field, bounded, saved."""

import pytest
import torch

from pincode.core.stats import NormStats
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.model.reference_reader import (
    MAX_CORRECTION_STDS,
    READER_DILATIONS,
    READER_KERNEL,
    ReferenceReader,
    reader_features,
)
from tests.model.synthetic_history import full_model_config

STATS = NormStats(x_mean=10.0, y_mean=5.0, pos_std=8.0, v_std=0.5, omega_std=0.2)
REACH = sum(d * (READER_KERNEL - 1) // 2 for d in READER_DILATIONS)
"""Samples either side that reach an output: 14 at the default taps and dilations."""


def _perturbed(reader: ReferenceReader, seed: int = 0) -> ReferenceReader:
    """The reader with every weight random (a trained one), so that its output depends on its inputs."""
    torch.manual_seed(seed)
    with torch.no_grad():
        for p in reader.parameters():
            p.copy_(torch.randn_like(p) * 0.5)
    return reader


def test_a_new_reader_returns_the_reference_unchanged():
    reader = ReferenceReader(8, 0.5, 0.2, 60.0, context_features=3)
    controls = torch.rand(2, 4, 61, 2)
    assert torch.equal(reader(controls, 1.0, torch.randn(2, 4, 3)), controls)


def test_a_model_with_a_new_reader_forecasts_as_the_one_without():
    torch.manual_seed(0)
    base = PINCoDE(full_model_config(6), STATS).eval()
    with_reader = PINCoDE(full_model_config(6, reference_reader=8), STATS).eval()
    missing, unexpected = with_reader.load_state_dict(base.state_dict(), strict=False)
    assert unexpected == [] and missing and all(k.startswith("reference_reader.") for k in missing)
    pose, controls, history = torch.randn(2, 3, 3), torch.rand(2, 3, 11, 2), torch.randn(2, 3, 6, 5) * 0.1
    with torch.no_grad():
        assert torch.equal(
            with_reader.forecast(pose, controls, 1.0, history), base.forecast(pose, controls, 1.0, history)
        )
    assert with_reader.n_parameters("active") > base.n_parameters("active")


def test_the_reader_looks_ahead_within_its_reach_and_no_further():
    reader = _perturbed(ReferenceReader(8, 0.5, 0.2, 60.0))
    controls = 0.1 + torch.rand(1, 2, 61, 2)  # moving throughout: the whole-horizon features stay as they are
    k = 40
    moved = controls.clone()
    moved[0, 0, k] += 1.0
    with torch.no_grad():
        delta = (reader(moved, 1.0) - reader(controls, 1.0)).abs().sum(-1)[0]  # (R, T)
    assert delta[0, k - REACH : k].max() > 0  # earlier samples see a change ahead of them (non-causal)
    assert delta[0, : k - REACH].max() == 0 and delta[0, k + REACH + 1 :].max() == 0
    assert delta[1].max() == 0  # robots are read independently


def test_the_end_of_the_motion_reaches_every_sample():
    """Whether the reference moves again later is read over the whole horizon: removing the last motion,
    far beyond the convolutions' reach, changes the correction of the samples at rest before it."""
    reader = _perturbed(ReferenceReader(8, 0.5, 0.2, 60.0))
    controls = torch.zeros(1, 1, 61, 2)
    controls[0, 0, :5, 0] = 1.0  # moves, rests ...
    controls[0, 0, 55:, 0] = 1.0  # ... and moves again at 55 s
    ended = controls.clone()
    ended[0, 0, 55:] = 0.0  # the plans end at 5 s
    with torch.no_grad():
        delta = (reader(ended, 1.0) - reader(controls, 1.0)).abs().sum(-1)[0, 0]
    assert delta[20] > 0  # 35 s before the motion removed, beyond the reach of 14 samples
    features = reader_features(ended, 1.0, 0.5, 0.2, 60.0)[0]  # (5, T)
    assert features[3, :5].tolist() == [1.0] * 5 and features[3, 5:].max() == 0  # no motion ahead
    assert torch.allclose(features[4, 4:8], torch.tensor([0.0, 1.0, 2.0, 3.0]) / 60.0)  # resting since 4 s


def test_the_correction_is_bounded_by_two_stds():
    reader = _perturbed(ReferenceReader(8, 0.5, 0.2, 60.0))
    with torch.no_grad():
        reader.net[-1].bias.fill_(100.0)  # saturate
        controls = torch.zeros(1, 1, 20, 2)
        out = reader(controls, 1.0)
    assert torch.allclose(out[..., 0], torch.full((1, 1, 20), MAX_CORRECTION_STDS * 0.5))
    assert torch.allclose(out[..., 1], torch.full((1, 1, 20), MAX_CORRECTION_STDS * 0.2))


def test_a_reader_built_for_a_context_refuses_a_missing_one():
    reader = ReferenceReader(4, 0.5, 0.2, 60.0, context_features=3)
    with pytest.raises(ValueError, match=r"\(1, 2, 3\) context, got None"):
        reader(torch.zeros(1, 2, 5, 2), 1.0)


def test_a_model_with_a_reader_round_trips_through_its_artifact(tmp_path):
    model = PINCoDE(full_model_config(6, reference_reader=4), STATS)
    _perturbed(model.reference_reader)
    loaded = load_artifact(save_artifact(model, tmp_path / "m"))
    assert loaded.config.reference_reader == 4
    pose, controls, history = torch.randn(2, 3, 3), torch.rand(2, 3, 9, 2), torch.randn(2, 3, 6, 5) * 0.1
    with torch.no_grad():
        assert torch.equal(
            loaded.forecast(pose, controls, 1.0, history), model.eval().forecast(pose, controls, 1.0, history)
        )


def test_the_reader_width_is_checked():
    with pytest.raises(Exception, match="reference_reader"):
        ModelConfig(reference_reader=-1)


def test_the_motion_features_are_read_from_the_reference_as_given():
    """A learnt turn-rate bias moves every corrected sample: whether the reference moves again is read from
    the reference before the correction (``given``)."""
    given = torch.zeros(1, 1, 10, 2)
    given[0, 0, :3, 0] = 1.0
    corrected = given + torch.tensor([0.0, 0.01])  # the history encoder's bias on omega
    features = reader_features(corrected, 1.0, 0.5, 0.2, 60.0, given)[0]
    assert features[3].tolist() == [1.0] * 3 + [0.0] * 7
    assert reader_features(corrected, 1.0, 0.5, 0.2, 60.0)[0][3].min() == 1.0  # the corrected one moves throughout


def test_a_model_without_controls_has_no_reader_to_train():
    cfg = full_model_config(6, reference_reader=8, controls=False, field_inputs="latent", unicycle_prior=False)
    assert not cfg.uses_reference_reader and PINCoDE(cfg, STATS).reference_reader is None
