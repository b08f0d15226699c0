"""Baseline ``transformer``: attends to the whole control sequence, then decodes autoregressively.

Encoder: the ``T - 1`` step control features (plus sinusoidal positions) through ``layers``
pre-norm self-attention layers, no mask: every step sees every control of the horizon. Decoder:
``layers`` pre-norm layers with causal self-attention over its own past tokens (cached keys and
values, so decoding is ``O(T)`` layer passes) and cross-attention to the encoded controls. Token
``k`` is the embedding of the initial state (``k = 0``) or of the residual emitted at step
``k - 1``, plus the step-``k`` control features and position; its output is step ``k``'s
residual. Sinusoidal positions let it run at any horizon; it is not causal in the controls, so a
shorter horizon is evaluated by reading the prefix of the longest forecast.
"""

from __future__ import annotations

import math
from typing import cast

import torch
from torch import nn

from pincode.baselines.residual import ResidualForecaster, zero_head
from pincode.baselines.spec import NetSpec


def sinusoidal_positions(steps: int, width: int, device: torch.device, dtype: torch.dtype) -> torch.Tensor:
    """``(steps, width)`` the usual sine/cosine position codes (``width`` even or odd)."""
    pos = torch.arange(steps, device=device, dtype=dtype)[:, None]
    freq = torch.exp(torch.arange(0, width, 2, device=device, dtype=dtype) * (-math.log(10000.0) / width))
    table = torch.zeros(steps, width, device=device, dtype=dtype)
    table[:, 0::2] = torch.sin(pos * freq)
    table[:, 1::2] = torch.cos(pos * freq)[:, : width // 2]
    return table


def attend(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, causal: bool = False) -> torch.Tensor:
    """Scaled dot-product attention ``(S, h, Lq, d) x (S, h, Lk, d) -> (S, h, Lq, d)`` with plain matmuls.

    (On the CPU, torch's fused kernel costs milliseconds per call for one-token queries; this is
    tens of microseconds.) ``causal`` masks key ``j > i`` for query ``i`` (``Lq == Lk``).
    """
    if q.shape[-2] == 1 and not causal:  # one query: broadcasting beats thousands of tiny matmuls
        weights = torch.softmax((q * k).sum(-1) * (q.shape[-1] ** -0.5), dim=-1)  # (S, h, Lk)
        return (weights.unsqueeze(-1) * v).sum(-2, keepdim=True)
    scores = torch.matmul(q, k.transpose(-1, -2)) * (q.shape[-1] ** -0.5)
    if causal:
        n = q.shape[-2]
        mask = torch.ones(n, n, dtype=torch.bool, device=q.device).triu(1)
        scores = scores.masked_fill(mask, float("-inf"))
    return torch.matmul(torch.softmax(scores, dim=-1), v)


class _DecoderLayer(nn.Module):
    """Pre-norm decoder layer: cached causal self-attention, cross-attention, feed-forward."""

    def __init__(self, width: int, heads: int, ff_width: int) -> None:
        super().__init__()
        self.heads = heads
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(width), nn.LayerNorm(width), nn.LayerNorm(width)
        self.qkv = nn.Linear(width, 3 * width)
        self.self_out = nn.Linear(width, width)
        self.q_cross = nn.Linear(width, width)
        self.kv_cross = nn.Linear(width, 2 * width)
        self.cross_out = nn.Linear(width, width)
        self.ff = nn.Sequential(nn.Linear(width, ff_width), nn.GELU(), nn.Linear(ff_width, width))

    def _split(self, x: torch.Tensor) -> torch.Tensor:
        """``(S, L, W) -> (S, heads, L, W / heads)``."""
        s, length, width = x.shape
        return x.view(s, length, self.heads, width // self.heads).transpose(1, 2)

    def _merge(self, x: torch.Tensor) -> torch.Tensor:
        """``(S, heads, L, d) -> (S, L, heads * d)``."""
        s, _, length, _ = x.shape
        return x.transpose(1, 2).reshape(s, length, -1)

    def memory_kv(self, memory: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Cross-attention keys and values of the encoded controls, computed once per forecast."""
        k, v = self.kv_cross(memory).chunk(2, dim=-1)
        return self._split(k), self._split(v)

    def forward(
        self,
        x: torch.Tensor,
        cache: dict[str, torch.Tensor] | None,
        memory_kv: tuple[torch.Tensor, torch.Tensor],
        position: int = 0,
    ) -> torch.Tensor:
        """``x (S, L, W)``: a whole sequence under a causal mask (``cache=None``), or, without autograd,
        the one token at ``position`` with ``cache`` holding preallocated key/value buffers
        ``(S, heads, T, d)`` that it fills in place."""
        q, k, v = self.qkv(self.norm1(x)).chunk(3, dim=-1)
        q, k, v = self._split(q), self._split(k), self._split(v)
        if cache is not None:
            cache["k"][:, :, position : position + 1] = k
            cache["v"][:, :, position : position + 1] = v
            k, v = cache["k"][:, :, : position + 1], cache["v"][:, :, : position + 1]
        attn = attend(q, k, v, causal=cache is None)  # past only: causal
        x = x + self.self_out(self._merge(attn))
        q = self._split(self.q_cross(self.norm2(x)))
        x = x + self.cross_out(self._merge(attend(q, *memory_kv)))
        return x + self.ff(self.norm3(x))


class TransformerForecaster(ResidualForecaster):
    """Encoder over the whole control sequence, autoregressive decoder of per-step residuals."""

    def __init__(self, spec: NetSpec) -> None:
        super().__init__(spec)
        w = spec.width
        ff = spec.ff_width or 2 * w
        self.embed_controls = nn.Linear(spec.step_features, w)
        layer = nn.TransformerEncoderLayer(
            w, spec.heads, dim_feedforward=ff, dropout=0.0, batch_first=True, norm_first=True, activation="gelu"
        )
        self.encoder = nn.TransformerEncoder(layer, spec.layers, enable_nested_tensor=False)
        self.embed_init = nn.Linear(spec.init_features, w)
        self.embed_residual = nn.Linear(spec.out_features, w)
        self.embed_step = nn.Linear(spec.step_features, w)
        self.decoder = nn.ModuleList(_DecoderLayer(w, spec.heads, ff) for _ in range(spec.layers))
        self.norm = nn.LayerNorm(w)
        self.head = zero_head(w, spec.out_features)

    def core(self, init: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
        """``init (S, F0)``, ``steps (S, T-1, Fs)`` -> ``(S, T-1, out_features)``, decoded autoregressively.

        With gradients on, the autoregressive decode runs without autograd and a second, parallel
        causal pass over the same fed-back residuals carries the gradient: its output is the same
        forecast (same weights, causal mask), but backpropagation does not flow through the fed-back
        inputs (like truncated BPTT), which makes training about ``T`` times fewer layer passes.
        """
        n = steps.shape[1]
        pos = sinusoidal_positions(n, self.spec.width, steps.device, steps.dtype)  # (T-1, W)
        memory = self.encoder(self.embed_controls(steps) + pos)
        memory_kv = [cast(_DecoderLayer, layer).memory_kv(memory) for layer in self.decoder]
        step_tokens = self.embed_step(steps) + pos  # (S, T-1, W)
        start = self.embed_init(init)[:, None]  # (S, 1, W)
        if not torch.is_grad_enabled():  # inference: decode step by step
            return self._decode(start, step_tokens, memory_kv)
        with torch.no_grad():
            fed_back = self._decode(start, step_tokens, memory_kv)
        x = torch.cat((start, self.embed_residual(fed_back[:, :-1])), dim=1) + step_tokens
        for layer, kv in zip(self.decoder, memory_kv):
            x = layer(x, None, kv)
        return self.head(self.norm(x))

    def _decode(self, start: torch.Tensor, step_tokens: torch.Tensor, memory_kv: list) -> torch.Tensor:
        """Autoregressive decoding (no autograd) with in-place key/value buffers: ``(S, T-1, out_features)``."""
        s, n, w = step_tokens.shape
        heads = self.spec.heads
        caches = [
            {"k": step_tokens.new_empty(s, heads, n, w // heads), "v": step_tokens.new_empty(s, heads, n, w // heads)}
            for _ in self.decoder
        ]
        token, outputs = start, []
        for k in range(n):
            x = token + step_tokens[:, k : k + 1]
            for layer, cache, kv in zip(self.decoder, caches, memory_kv):
                x = layer(x, cache, kv, position=k)
            residual = self.head(self.norm(x))  # (S, 1, out)
            outputs.append(residual)
            token = self.embed_residual(residual)
        return torch.cat(outputs, dim=1)
