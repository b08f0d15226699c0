"""The fully connected networks of the model: encoder, decoder and vector field bodies."""

from __future__ import annotations

import torch
from torch import nn


def mlp(n_in: int, hidden: int, n_out: int, layers: int, final: nn.Module | None = None) -> nn.Sequential:
    """An MLP of ``layers`` linear layers (``layers - 1`` hidden layers of width ``hidden``, SiLU).

    ``final`` (e.g. ``nn.Tanh()``) is appended after the last linear layer when given.
    """
    if layers < 1:
        raise ValueError(f"layers must be >= 1, got {layers}")
    sizes = [n_in] + [hidden] * (layers - 1) + [n_out]
    modules: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        modules.append(nn.Linear(a, b))
        if i < layers - 1:
            modules.append(nn.SiLU())
    if final is not None:
        modules.append(final)
    return nn.Sequential(*modules)


def last_linear(net: nn.Sequential) -> nn.Linear:
    """The last ``nn.Linear`` of an MLP (for zero initialisation)."""
    for module in reversed(net):
        if isinstance(module, nn.Linear):
            return module
    raise ValueError("network has no linear layer")


def zero_last(net: nn.Sequential) -> None:
    """Set the last linear layer's weight and bias to zero."""
    layer = last_linear(net)
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()


class SkipMLP(nn.Module):
    """``mlp(x) + A x``: an MLP with a linear shortcut ``A`` (no bias).

    ``A`` starts as the identity on the leading ``min(n_in, n_out)`` dimensions and the MLP's last
    layer at zero, so the module starts as (a truncation of) the identity.
    """

    def __init__(self, n_in: int, hidden: int, n_out: int, layers: int) -> None:
        super().__init__()
        self.net = mlp(n_in, hidden, n_out, layers)
        zero_last(self.net)
        self.skip = nn.Linear(n_in, n_out, bias=False)
        with torch.no_grad():
            self.skip.weight.copy_(torch.eye(n_out, n_in))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x) + self.skip(x)
