"""A PINCoDE that reads each robot's plan context: unchanged at initialisation, read once trained, checked, saved."""

import numpy as np
import pytest
import torch

from pincode.core.errors import DataError
from pincode.core.stats import NormStats
from pincode.data.plan_context import PLAN_CONTEXT_FEATURES, PLAN_KINDS, context_of, no_context
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.history import reads_plan_context
from pincode.model.pincode_model import PINCoDE
from tests.model.synthetic_history import full_model_config

STATS = NormStats(x_mean=10.0, y_mean=5.0, pos_std=8.0, v_std=0.5, omega_std=0.2)


def _inputs(seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    pose = torch.randn(2, 3, 3, generator=g)
    controls = torch.rand(2, 3, 21, 2, generator=g)
    controls[:, :, 12:] = 0.0  # the known plans end at 12 s: what follows is what the context informs
    history = torch.randn(2, 3, 6, 5, generator=g) * 0.1
    return pose, controls, history


def _contexts(kind: str) -> torch.Tensor:
    """Every robot's known plan ends at a waypoint of ``kind`` 12 s after the start."""
    row = context_of(PLAN_KINDS.index(kind), 12.0)
    return torch.from_numpy(np.broadcast_to(row, (2, 3, PLAN_CONTEXT_FEATURES)).copy())


def _trained(model: PINCoDE, seed: int = 1) -> PINCoDE:
    """Every learnt weight random, as after training, so the output depends on every input."""
    torch.manual_seed(seed)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if not name.startswith("autoencoder."):
                p.copy_(torch.randn_like(p) * 0.3)
    return model


def test_a_new_model_ignores_the_context_its_zero_initialised_outputs_have_not_learnt_to_read():
    torch.manual_seed(0)
    base = PINCoDE(full_model_config(6, reference_reader=4, zero_init_field=True), STATS).eval()
    model = PINCoDE(full_model_config(6, reference_reader=4, zero_init_field=True, plan_context=True), STATS).eval()
    assert reads_plan_context(model) and not reads_plan_context(base)
    assert model.n_parameters("active") > base.n_parameters("active")
    pose, controls, history = _inputs()
    with torch.no_grad():
        fetch = model.forecast(pose, controls, 1.0, history, _contexts("fetch"))
        assert torch.equal(model.forecast(pose, controls, 1.0, history, _contexts("park")), fetch)
        assert torch.equal(model.forecast(pose, controls, 1.0, history), fetch)


def test_a_trained_model_reads_the_kind_and_none_means_nothing_known():
    model = _trained(PINCoDE(full_model_config(6, reference_reader=4, plan_context=True), STATS)).eval()
    pose, controls, history = _inputs()
    with torch.no_grad():
        fetch = model.forecast(pose, controls, 1.0, history, _contexts("fetch"))
        park = model.forecast(pose, controls, 1.0, history, _contexts("park"))
        unknown = model.forecast(pose, controls, 1.0, history, torch.from_numpy(no_context((2, 3))))
        missing = model.forecast(pose, controls, 1.0, history)
    assert not torch.allclose(fetch, park)
    assert torch.equal(missing, unknown)


def test_a_plan_context_of_the_wrong_shape_is_refused_by_name():
    model = PINCoDE(full_model_config(6, plan_context=True), STATS)
    pose, controls, history = _inputs()
    with pytest.raises(DataError, match="plan_context must be"):
        model.forecast(pose, controls, 1.0, history, torch.zeros(2, 3, PLAN_CONTEXT_FEATURES - 1))


def test_joint_and_no_controls_models_ignore_the_switch():
    assert not reads_plan_context(PINCoDE(full_model_config(0, layout="joint", plan_context=True), STATS))
    assert not reads_plan_context(PINCoDE(full_model_config(6, controls=False, plan_context=True), STATS))


def test_a_saved_model_with_a_plan_context_loads_and_forecasts_the_same(tmp_path):
    model = _trained(PINCoDE(full_model_config(6, reference_reader=4, plan_context=True), STATS)).eval()
    folder = save_artifact(model, tmp_path / "m")
    loaded = load_artifact(folder).eval()
    assert reads_plan_context(loaded)
    pose, controls, history = _inputs()
    with torch.no_grad():
        assert torch.equal(
            loaded.forecast(pose, controls, 1.0, history, _contexts("fetch")),
            model.forecast(pose, controls, 1.0, history, _contexts("fetch")),
        )
