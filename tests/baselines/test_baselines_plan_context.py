"""The ``*_full`` baselines' plan context: PINCoDE's plan context in their initial state (equal inputs)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from pincode.baselines.artifact import load_baseline, save_baseline
from pincode.baselines.registry import build_learned
from pincode.baselines.spec import NetSpec
from pincode.core.errors import ConfigError, DataError
from pincode.data.plan_context import PLAN_CONTEXT_FEATURES, PLAN_KINDS, context_of, no_context
from pincode.model.history import reads_plan_context
from pincode.train.baselines import full_inputs
from tests.baselines.test_baselines_full import FULL, MODEL, _inputs, _perturb, _spec


def _contexts(kind: str, robots: int = 3) -> torch.Tensor:
    row = context_of(PLAN_KINDS.index(kind), 4.0)
    return torch.from_numpy(np.broadcast_to(row, (2, robots, PLAN_CONTEXT_FEATURES)).copy())


@pytest.mark.parametrize("name", FULL)
def test_a_full_baseline_with_the_plan_context_reads_the_kind_and_none_means_nothing_known(name):
    init, controls, history = _inputs()
    plain = build_learned(_spec(name))
    model = _perturb(build_learned(_spec(name, plan_context=True))).eval()
    assert model.spec.init_features == plain.spec.init_features + PLAN_CONTEXT_FEATURES
    assert reads_plan_context(model) and not reads_plan_context(plain)
    assert model.spec.inputs()["plan_context"] and not plain.spec.inputs()["plan_context"]
    with torch.no_grad():
        fetch = model.forecast(init, controls, 1.0, history, _contexts("fetch"))
        park = model.forecast(init, controls, 1.0, history, _contexts("park"))
        unknown = model.forecast(init, controls, 1.0, history, torch.from_numpy(no_context((2, 3))))
        assert (fetch - park).abs().max() > 1e-5
        assert torch.equal(model.forecast(init, controls, 1.0, history), unknown)
        with pytest.raises(DataError, match="plan_context must be"):
            model.forecast(init, controls, 1.0, history, _contexts("fetch", robots=2))


def test_only_a_full_baseline_reads_it_and_it_follows_pincode(tmp_path):
    with pytest.raises(ConfigError, match="only a _full baseline reads the plan context"):
        NetSpec(name="gru", width=8, plan_context=True)
    assert full_inputs(dataclasses.replace(MODEL, plan_context=True))["plan_context"] is True
    assert "plan_context" not in full_inputs(MODEL)
    model = _perturb(build_learned(_spec("tcn_full", plan_context=True))).eval()
    loaded = load_baseline(save_baseline(model, tmp_path / "tcn_full"))
    init, controls, history = _inputs()
    with torch.no_grad():
        assert torch.equal(
            loaded.forecast(init, controls, 1.0, history, _contexts("return")),
            model.forecast(init, controls, 1.0, history, _contexts("return")),
        )
