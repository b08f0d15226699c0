"""Baseline ``tcn``: a temporal convolution network over the step controls (causal, dilated).

Input per step: the step's control features projected to ``width`` channels plus the projected
initial-state vector (broadcast over time). ``layers`` residual levels, level ``i`` with two causal
convolutions of dilation ``2**i`` (receptive field ``1 + 2 (k - 1)(2**layers - 1)`` steps). Causal:
the forecast of a prefix is the prefix of the forecast.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from pincode.baselines.residual import ResidualForecaster, zero_head
from pincode.baselines.spec import NetSpec


class _CausalConv(nn.Module):
    """A 1-D convolution padded on the left only: output ``t`` sees inputs ``<= t``."""

    def __init__(self, channels: int, kernel_size: int, dilation: int) -> None:
        super().__init__()
        self.pad = (kernel_size - 1) * dilation
        self.conv = nn.Conv1d(channels, channels, kernel_size, dilation=dilation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(S, C, T) -> (S, C, T)``."""
        return self.conv(F.pad(x, (self.pad, 0)))


class _Level(nn.Module):
    """Two causal convolutions with ReLU and a residual connection."""

    def __init__(self, channels: int, kernel_size: int, dilation: int) -> None:
        super().__init__()
        self.conv1 = _CausalConv(channels, kernel_size, dilation)
        self.conv2 = _CausalConv(channels, kernel_size, dilation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(S, C, T) -> (S, C, T)``."""
        return torch.relu(x + self.conv2(torch.relu(self.conv1(x))))


class TCNForecaster(ResidualForecaster):
    """Dilated causal TCN residual forecaster."""

    def __init__(self, spec: NetSpec) -> None:
        super().__init__(spec)
        self.embed_step = nn.Linear(spec.step_features, spec.width)
        self.embed_init = nn.Linear(spec.init_features, spec.width)
        self.levels = nn.ModuleList(_Level(spec.width, spec.kernel_size, 2**i) for i in range(spec.layers))
        self.head = zero_head(spec.width, spec.out_features)

    def core(self, init: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
        """``init (S, F0)``, ``steps (S, T-1, Fs)`` -> ``(S, T-1, out_features)``."""
        x = torch.relu(self.embed_step(steps) + self.embed_init(init)[:, None])  # (S, T-1, C)
        x = x.transpose(1, 2)
        for level in self.levels:
            x = level(x)
        return self.head(x.transpose(1, 2))
