"""The vocabulary defined once (``pincode.core``): one heading formula for every array type, one stats class."""

from __future__ import annotations

import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from pincode.core import SERIES, NormStats, wrap_angle
from pincode.core.channels import CONTROL, OMEGA, POSE, THETA
from pincode.core.errors import DataError

RAW = [math.pi, -math.pi, 3 * math.pi, -3 * math.pi + 1e-9, 0.5, -0.5 - 4 * math.pi, 0.0, 7.0, -7.0]
WRAPPED = [math.pi, math.pi, math.pi, -math.pi + 1e-9, 0.5, -0.5, 0.0, 7.0 - 2 * math.pi, -7.0 + 2 * math.pi]


@pytest.mark.parametrize("kind", ["numpy", "torch64", "float"])
def test_wrap_angle_is_half_open_at_minus_pi_for_every_array_type(kind):
    if kind == "numpy":
        out = np.asarray(wrap_angle(np.array(RAW)))
    elif kind == "torch64":
        t = wrap_angle(torch.tensor(RAW, dtype=torch.float64))
        assert isinstance(t, torch.Tensor) and t.dtype == torch.float64
        out = t.numpy()
    else:
        out = np.array([wrap_angle(a) for a in RAW])
    np.testing.assert_allclose(out, WRAPPED, atol=1e-12)
    assert np.all(out > -math.pi) and np.all(out <= math.pi)
    np.testing.assert_allclose(np.exp(1j * out), np.exp(1j * np.array(RAW)), atol=1e-12)


def test_wrap_angle_numpy_and_torch_agree_bit_for_bit_and_keep_float32():
    a = np.random.default_rng(0).uniform(-20, 20, 1000).astype(np.float32)
    t = wrap_angle(torch.from_numpy(a))
    assert t.dtype == torch.float32
    assert np.array_equal(t.numpy(), wrap_angle(a))


def test_wrap_angle_passes_nan_without_a_warning_and_has_slope_one():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = wrap_angle(np.array([np.nan, np.inf, 1.0]))
    assert np.isnan(out[0]) and np.isnan(out[1]) and out[2] == pytest.approx(1.0)
    x = torch.tensor([0.3, 4.0, -9.0], requires_grad=True)
    wrap_angle(x).sum().backward()
    assert torch.equal(x.grad, torch.ones(3))


def test_channels_are_the_series_row_order():
    assert SERIES == POSE + CONTROL == ("x", "y", "theta", "v", "omega")
    assert SERIES[THETA] == "theta" and SERIES[OMEGA] == "omega"


def test_norm_stats_round_trip_defaults_and_coercion():
    stats = NormStats(x_mean=10.0, y_mean=5.0, pos_std=8.0, v_std=0.5, omega_std=0.2)
    assert NormStats.from_dict(stats.to_dict()) == stats
    assert NormStats() == NormStats(0.0, 0.0, 1.0, 1.0, 1.0)
    assert NormStats.coerce(stats) is stats
    assert NormStats.coerce({**stats.to_dict(), "extra": 1}) == stats
    assert NormStats.coerce(SimpleNamespace(**stats.to_dict())) == stats
    with pytest.raises(DataError, match="missing field.*omega_std"):
        NormStats.coerce({k: v for k, v in stats.to_dict().items() if k != "omega_std"})
    with pytest.raises(DataError, match="keys"):
        NormStats.from_dict({"x_mean": 1.0})


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("pos_std", 0.0, "pos_std must be > 0"),
        ("v_std", -1.0, "v_std must be > 0"),
        ("x_mean", float("nan"), "x_mean must be a finite number"),
        ("y_mean", "3", "y_mean must be a finite number"),
        ("omega_std", True, "omega_std must be a finite number"),
    ],
)
def test_norm_stats_refuses_bad_values_naming_the_field(field, value, match):
    with pytest.raises(DataError, match=match):
        NormStats(**{field: value})
