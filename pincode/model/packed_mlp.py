"""The vector field's MLP for inference: oneDNN linear layers on prepacked weights, activations in place.

An inference forecast spends most of its time in the field's MLP, evaluated four times per RK4 step
(the paper model: 240 evaluations of ``30 -> 512 -> 512 -> 512 -> 512 -> 630`` on every sequence).
``nn.Sequential`` runs each layer as ``addmm`` (the bias copied into a new output, then MKL's sgemm,
which packs the weight again at every call) and then SiLU or Tanh into another new tensor. Here each
linear layer is one ``mkldnn::_linear_pointwise`` call on weights packed once by
``mkldnn::_reorder_linear_weight``, the activation runs in place on its output, and Tanh is
``2 sigmoid(2 a) - 1`` with the factor 2 folded into the packed weights and bias (exact: a power of
two), a sigmoid and two in-place passes, where ATen's tanh costs 4x a sigmoid. Measured on an AMD EPYC
(docs/benchmarks.md, "Inference"): with its AVX-512 kernels MKL's sgemm runs AVX2 code on this CPU
and oneDNN AVX-512 code (a field evaluation 0.41x the module's time); with the AVX2 kernels
(``ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2``) both engines are level and the in-place
activations and the cheaper Tanh give 0.81x. oneDNN's own fused activations (its post-ops) were
measured too: as fast on AVX-512, slower with AVX2 (0.95x), so they are not used.

Inference only: where a gradient is needed, under autocast, on another device or dtype, for another
layer pattern, below :data:`MIN_ROWS` rows or where torch lacks oneDNN, :func:`packed_mlp` returns
None and the caller runs the module itself. The same function to float rounding (oneDNN sums in
another order, and the Tanh's formula: about 1e-7 on a field evaluation; ``tests/model/test_packed_mlp.py``).
"""

from __future__ import annotations

import weakref

import torch
from torch import nn

MIN_ROWS = 8
"""Fewest input rows the packed path runs for: below, oneDNN's per-call cost exceeds what it saves
(batch-1 latency of the paper's field: 0.28 ms packed against 0.20 ms as ``nn.Sequential``)."""

_ACTIVATIONS: dict[type[nn.Module], str] = {nn.SiLU: "silu", nn.Tanh: "tanh", nn.ReLU: "relu"}
"""The activations a packed layer may be followed by, by name."""

_CACHE: weakref.WeakKeyDictionary[nn.Sequential, tuple[tuple, PackedMLP]] = weakref.WeakKeyDictionary()
"""Each network's packed weights, with the key of the parameters they were packed from (outside the module:
oneDNN's packed tensors cannot be copied or pickled, and a deep copy of the model must not carry them)."""


class PackedMLP:
    """``net(x)`` for ``(rows, in)`` float32 inputs, one oneDNN call per linear layer (see the module doc).

    Args:
        layers: ``(weight, bias, activation)`` per linear layer in order; ``activation`` is one of
            ``"silu"``, ``"tanh"``, ``"relu"``, ``"none"``.
        rows_hint: the batch the weights are packed for (any number of rows runs).
    """

    def __init__(self, layers: list[tuple[torch.Tensor, torch.Tensor | None, str]], rows_hint: int) -> None:
        self.layers = []
        for weight, bias, activation in layers:
            weight, bias = weight.detach(), None if bias is None else bias.detach()
            if activation == "tanh":  # tanh(a) = 2 sigmoid(2 a) - 1: the layer computes 2 a (exactly)
                weight, bias = weight * 2, None if bias is None else bias * 2
            self.layers.append((torch.ops.mkldnn._reorder_linear_weight(weight, rows_hint), bias, activation))

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        """``(rows, in) -> (rows, out)``."""
        for weight, bias, activation in self.layers:
            x = torch.ops.mkldnn._linear_pointwise(x, weight, bias, "none", [], "")
            if activation == "silu":
                nn.functional.silu(x, inplace=True)
            elif activation == "tanh":
                torch.sigmoid_(x).mul_(2).sub_(1)
            elif activation == "relu":
                torch.relu_(x)
        return x


def _pattern(net: nn.Sequential) -> list[tuple[torch.Tensor, torch.Tensor | None, str]] | None:
    """``net`` as ``(weight, bias, activation)`` per linear layer, or None where it is not Linear[, act]..."""
    modules, i = list(net), 0
    layers: list[tuple[torch.Tensor, torch.Tensor | None, str]] = []
    while i < len(modules):
        linear = modules[i]
        if not isinstance(linear, nn.Linear):
            return None
        activation = "none"
        if i + 1 < len(modules) and not isinstance(modules[i + 1], nn.Linear):
            activation = _ACTIVATIONS.get(type(modules[i + 1]), "")
            if not activation:
                return None
            i += 1
        layers.append((linear.weight, linear.bias, activation))
        i += 1
    return layers or None


def packed_applies(net: nn.Module, x: torch.Tensor) -> bool:
    """Whether :func:`packed_mlp` runs ``net`` on ``x`` ``(rows, in)``: inference (no gradient wanted),
    autocast off, float32 CPU tensors, at least :data:`MIN_ROWS` rows, torch built with oneDNN."""
    return (
        isinstance(net, nn.Sequential)
        and x.ndim == 2
        and x.shape[0] >= MIN_ROWS
        and x.dtype == torch.float32
        and x.device.type == "cpu"
        and not (torch.is_grad_enabled() and (x.requires_grad or any(p.requires_grad for p in net.parameters())))
        and not torch.is_autocast_enabled("cpu")
        and torch.backends.mkldnn.is_available()
    )


def packed_mlp(net: nn.Module, x: torch.Tensor) -> PackedMLP | None:
    """The :class:`PackedMLP` of ``net`` for inputs like ``x`` (packed once, again after the weights change),
    or None where it does not apply (:func:`packed_applies`, or a layer pattern other than Linear[, SiLU |
    Tanh | ReLU] ...)."""
    if not packed_applies(net, x):
        return None
    assert isinstance(net, nn.Sequential)
    params = list(net.parameters())
    key = tuple((p.data_ptr(), p._version, tuple(p.shape)) for p in params)
    found = _CACHE.get(net)
    if found is not None and found[0] == key:
        return found[1]
    layers = _pattern(net)
    if layers is None or any(w.dtype != torch.float32 for w, _, _ in layers):
        return None
    packed = PackedMLP(layers, x.shape[0])
    _CACHE[net] = (key, packed)
    return packed
