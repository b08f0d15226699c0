"""Baselines ``gru`` and ``lstm``: a recurrent network over the step controls, started from the initial state.

The initial-state vector sets the hidden (and cell) state of every layer through a linear map and
a tanh; the network then reads one step's control features at a time and emits that step's
residual. Causal: the forecast of a prefix is the prefix of the forecast.
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.baselines.residual import ResidualForecaster, zero_head
from pincode.baselines.spec import NetSpec


class RecurrentForecaster(ResidualForecaster):
    """GRU (``spec.arch == "gru"``: ``gru``, ``gru_full``) or LSTM (``"lstm"``) residual forecaster."""

    def __init__(self, spec: NetSpec) -> None:
        super().__init__(spec)
        if spec.arch not in ("gru", "lstm"):
            raise ValueError(f"RecurrentForecaster builds gru or lstm, got {spec.name!r}")
        cell = nn.GRU if spec.arch == "gru" else nn.LSTM
        states = 1 if spec.arch == "gru" else 2
        self.init_state = nn.Linear(spec.init_features, states * spec.layers * spec.width)
        self.rnn = cell(spec.step_features, spec.width, num_layers=spec.layers, batch_first=True)
        self.head = zero_head(spec.width, spec.out_features)

    def core(self, init: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
        """``init (S, F0)``, ``steps (S, T-1, Fs)`` -> ``(S, T-1, out_features)``."""
        s = init.shape[0]
        layers, width = self.spec.layers, self.spec.width
        h = torch.tanh(self.init_state(init)).reshape(s, -1, layers, width).permute(1, 2, 0, 3).contiguous()
        state = h[0] if self.spec.arch == "gru" else (h[0], h[1])  # (layers, S, width) each
        hidden, _ = self.rnn(steps, state)
        return self.head(hidden)
