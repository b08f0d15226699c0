"""The ``*_full`` baselines' idle flag: PINCoDE's idle channel as a per-step input (equal inputs)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from pincode.baselines.registry import build_learned
from pincode.baselines.spec import NetSpec
from pincode.core.errors import ConfigError
from pincode.train.baselines import full_inputs
from tests.baselines.test_baselines_full import FULL, MODEL, _inputs, _perturb, _spec


def _stop_and_end(steps: int = 11) -> tuple[torch.Tensor, torch.Tensor]:
    """Controls at rest from 4 s: one moves again at 9 s (a planned stop), the other does not (the plans end)."""
    _, controls, _ = _inputs(steps=steps)
    ended = controls.clone()
    ended[:, :, 4:] = 0.0
    planned = ended.clone()
    planned[:, :, 9:] = controls[:, :, 9:]
    return ended, planned


@pytest.mark.parametrize("name", FULL)
def test_a_full_baseline_with_the_idle_flag_tells_the_end_of_the_plans_from_a_stop(name):
    init, _, history = _inputs()
    ended, planned = _stop_and_end()
    plain = _perturb(build_learned(_spec(name))).eval()
    idle = _perturb(build_learned(_spec(name, idle=True))).eval()
    assert idle.spec.step_features == plain.spec.step_features + 2
    assert idle.spec.inputs()["idle"] and not plain.spec.inputs()["idle"]
    with torch.no_grad():
        a, b = idle.forecast(init, ended, 1.0, history), idle.forecast(init, planned, 1.0, history)
        assert (a[:, :, 5:9] - b[:, :, 5:9]).abs().max() > 1e-5  # known before the motion resumes
        if name.startswith("tcn"):  # causal: without the flag a later motion cannot reach earlier steps
            a, b = plain.forecast(init, ended, 1.0, history), plain.forecast(init, planned, 1.0, history)
            assert torch.equal(a[:, :, :9], b[:, :, :9])


def test_the_flag_is_read_from_the_controls_as_given_and_only_by_a_full_baseline():
    spec = _spec("gru_full", idle=True)
    model = build_learned(spec)
    _, controls, _ = _inputs()
    controls[:, :, 6:] = 0.0
    extra = model.inputs.step_extra(torch.zeros(2, 3), controls + torch.tensor([0.0, 0.05]), 1.0, controls)
    assert extra.shape == (2, 3, 10, 6)
    assert extra[0, 0, :, 4].tolist() == [1.0] * 6 + [0.0] * 4  # the step's first sample moves again
    with pytest.raises(ConfigError, match="only a _full baseline reads the idle flag"):
        NetSpec(name="gru", width=8, idle=True)


def test_a_full_baseline_reads_the_idle_flag_when_pincode_has_the_idle_channel():
    assert full_inputs(dataclasses.replace(MODEL, idle_channel=True))["idle"] is True
    assert "idle" not in full_inputs(MODEL)
    assert full_inputs(dataclasses.replace(MODEL, idle_channel=True, history_s=0)) == {"idle": True}
