"""The field's MLP through oneDNN with packed weights (:mod:`pincode.model.packed_mlp`): inference only."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch
from torch import nn

from pincode.bench.inference import BENCH_STATS, PAPER_MODEL, synthetic_inputs
from pincode.model import packed_mlp as packed
from pincode.model.mlp import mlp
from pincode.model.pincode_model import PINCoDE, make_solver

pytestmark = pytest.mark.skipif(not torch.backends.mkldnn.is_available(), reason="torch built without oneDNN")


def _net(seed: int = 0) -> nn.Sequential:
    torch.manual_seed(seed)
    return mlp(6, 32, 15, 5, final=nn.Tanh()).eval()


def test_packed_mlp_is_the_module_within_float_rounding():
    """Pass: SiLU hidden layers and the final Tanh give the module's output within 1e-5, at any row count
    above the minimum (the weights packed for another batch); another net's output differs (not vacuous)."""
    net, x = _net(), torch.randn(40, 6)
    with torch.no_grad():
        fast = packed.packed_mlp(net, x)
        assert fast is not None
        for rows in (packed.MIN_ROWS, 40):
            assert torch.allclose(fast(x[:rows]), net(x[:rows]), atol=1e-5, rtol=0)
        assert (fast(x) - _net(1)(x)).abs().max() > 1e-3


def test_packed_mlp_only_for_inference():
    """Pass: None where a gradient is wanted, under autocast, for a float64 input, for few rows or an
    unsupported layer; the packed weights are taken again after the weights change in place."""
    net, x = _net(), torch.randn(16, 6)
    assert packed.packed_mlp(net, x) is None  # grad enabled and the weights require grad
    with torch.no_grad():
        assert packed.packed_mlp(net, x[: packed.MIN_ROWS - 1]) is None
        assert packed.packed_mlp(net, x.double()) is None
        assert packed.packed_mlp(nn.Sequential(nn.Linear(6, 4), nn.GELU()), x) is None
        with torch.autocast("cpu", dtype=torch.bfloat16):
            assert packed.packed_mlp(net, x) is None
        first = packed.packed_mlp(net, x)
        assert first is not None and packed.packed_mlp(net, x) is first  # cached
        net[0].weight.mul_(2)
        again = packed.packed_mlp(net, x)
        assert again is not None and again is not first
        assert torch.allclose(again(x), net(x), atol=1e-5, rtol=0)


@pytest.mark.parametrize("solver", ["torchcde", "fixed_rk4"])
def test_forecast_with_packed_field_matches_the_module_and_keeps_gradients(solver):
    """Pass: a joint forecast in inference (packed field) is the forecast with the packed path off within
    1e-4 m / rad; with gradients on, the packed path stays off and the weights get a gradient."""
    torch.manual_seed(0)
    config = replace(PAPER_MODEL, ae_hidden=32, field_hidden=32, solver=solver)
    model = PINCoDE(config, BENCH_STATS, solver=make_solver(config)).eval()
    pose0, controls, _ = synthetic_inputs(16, 10, 6, seed=2)
    with torch.no_grad():
        fast = model.forecast(pose0, controls, 1.0)
    slow = model.forecast(pose0, controls, 1.0)  # grad enabled: the module path
    assert (fast - slow).abs().max() < 1e-4
    slow.sum().backward()
    assert model.vector_field.net[0].weight.grad is not None
