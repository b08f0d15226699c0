"""The history encoder's first layer, SiLU and mean over the steps as one chunked autograd function.

``sum_t w[b, r, t] silu(feats[b, r, t] W^T + bias)`` for ``feats (B, R, Hh, F)`` with few features
(7) and many steps (300 at the demo): done by autograd, it writes ``B R Hh x H`` activations
three times (the product, SiLU, the pooling's input) and reads them back in the backward, and
the weight's gradient is a ``(H, B R Hh) x (B R Hh, F)`` product, a shape the CPU BLAS runs at
a third of the speed of its transpose. Here the robots go through in chunks that stay in cache,
the backward recomputes each chunk's product instead of saving it, and the weight's gradient is
taken as ``(feats^T g)^T``. The same numbers to float rounding
(``tests/model/test_history_encoder.py`` against the per-step reference, values and gradients).

Only the weight and bias get gradients (the features and weights are data); callers use it where
no input needs a gradient and autocast is off (:func:`pincode.model.history.pooled_mean` decides).
"""

from __future__ import annotations

from typing import Any

import torch
from torch.autograd.function import once_differentiable

CHUNK_ROWS = 16384
"""Steps (rows of ``feats``) per chunk: ``CHUNK_ROWS x H`` activations, 2 MiB at H = 32."""


def pooled_silu_sum(feats: torch.Tensor, weight: torch.Tensor, w: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """``(B, R, H)``: ``sum_t weight[b, r, t] silu(feats[b, r, t] @ w.T + bias)``.

    Args:
        feats: ``(B, R, Hh, F)`` inputs (no gradient); weight: ``(B, R, Hh)`` per-step weights (no gradient).
        w: ``(H, F)`` the linear layer's weight; bias: ``(H,)``.
    """
    out = _PooledSiLUSum.apply(feats, weight, w, bias)
    assert isinstance(out, torch.Tensor)
    return out


def _chunks(n_robots: int, steps: int) -> list[tuple[int, int]]:
    per = max(1, CHUNK_ROWS // max(steps, 1))
    return [(s, min(s + per, n_robots)) for s in range(0, n_robots, per)]


class _PooledSiLUSum(torch.autograd.Function):
    @staticmethod
    def forward(
        ctx: Any, feats: torch.Tensor, weight: torch.Tensor, w: torch.Tensor, bias: torch.Tensor
    ) -> torch.Tensor:
        b, r, steps, n_in = feats.shape
        flat = feats.reshape(b * r, steps, n_in)
        pool = weight.reshape(b * r, 1, steps).to(feats.dtype)
        out = feats.new_empty(b * r, w.shape[0])
        wt = w.t()
        for start, end in _chunks(b * r, steps):
            a = torch.addmm(bias, flat[start:end].reshape(-1, n_in), wt)
            torch.nn.functional.silu(a, inplace=True)
            out[start:end] = torch.bmm(pool[start:end], a.view(end - start, steps, -1)).squeeze(1)
        ctx.save_for_backward(flat, pool, w, bias)
        return out.view(b, r, -1)

    @staticmethod
    @once_differentiable  # the backward recomputes without a graph: a double backward raises
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[None, None, torch.Tensor, torch.Tensor]:
        flat, pool, w, bias = ctx.saved_tensors
        n_robots, steps, n_in = flat.shape
        grad = grad.reshape(n_robots, 1, -1)
        grad_w_t = torch.zeros(n_in, w.shape[0], dtype=w.dtype, device=w.device)
        grad_b = torch.zeros_like(bias)
        wt = w.t()
        for start, end in _chunks(n_robots, steps):
            x = flat[start:end].reshape(-1, n_in)
            a = torch.addmm(bias, x, wt)  # recomputed, not saved
            # the pooled gradient spread over the steps (w[t] g), through SiLU's derivative
            upstream = pool[start:end].transpose(1, 2) * grad[start:end]  # (n, steps, H)
            ga = torch.ops.aten.silu_backward(upstream.view(-1, a.shape[-1]), a)
            grad_w_t.addmm_(x.t(), ga)
            grad_b += ga.sum(0)
        return None, None, grad_w_t.t(), grad_b
