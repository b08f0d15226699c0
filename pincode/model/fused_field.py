"""One evaluation of the per_robot field's product ``f(z) X'(t)`` with a hand-written backward.

:class:`~pincode.model.field_product.FieldProduct` through autograd records some 50 graph nodes
per evaluation (the heading features, the MLP layer by layer, the product, the unicycle prior),
and a training step at the demo's 60 s makes 240 evaluations per window batch: the engine's
bookkeeping and the many small kernels cost about as much as the MLP's matrix products. Here one
evaluation is one node: the forward runs the same operations without a graph and keeps what the
backward needs (each layer's input and pre-activation, as autograd keeps them); the backward
writes the chain rule out with fused kernels (``silu_backward``, ``tanh_backward``, one product
per weight) and the heading features' derivative in closed form.

The function is :class:`PathFeatures` + :class:`VectorField` (an MLP of Linear and SiLU layers ending
in Linear and Tanh) + the unicycle prior, exactly; the same numbers to float rounding
(``tests/model/test_fused_field.py``: ``gradcheck`` in float64, and the model's forecasts,
losses and gradients against the autograd path and plain torchcde). :func:`fused_applies` says
where it is used; elsewhere (bf16 autocast, other MLPs, the joint prior) the autograd path runs.
Any float dtype works (the tests run it in float64); the model runs it in float32.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn
from torch.autograd.function import once_differentiable

from pincode.model.vector_field import PathFeatures, VectorField, heading_terms, unicycle_product


@dataclass(frozen=True)
class FusedSpec:
    """What one evaluation needs besides tensors: the field's shape and the features' constants.

    Attributes:
        latent, channels: L and C; scale: the output scale; unicycle: add the unicycle prior.
        c0, s0: ``(N,)`` cos and sin of the initial site headings (None: the field reads only ``z``);
        v_gain, w_gain: the features' control gains (:class:`PathFeatures`).
    """

    latent: int
    channels: int
    scale: float
    unicycle: bool
    c0: torch.Tensor | None
    s0: torch.Tensor | None
    v_gain: float
    w_gain: float


def fused_applies(field: VectorField, features: PathFeatures | None, device_type: str = "cpu") -> bool:
    """Whether :func:`fused_product` computes this field: Linear/SiLU layers ending in Linear + Tanh, no
    interaction term, no fleet prior, the unicycle prior only on latent 4 and 3 channels, path features
    with the heading (the ``pincode_no_heading`` ablation runs the autograd path) and without the idle
    channel (a model with one runs the autograd path), and autocast
    off on ``device_type`` (the tensors' device: under bf16 autocast the autograd path runs)."""
    layers = list(field.net)
    if len(layers) < 3 or not isinstance(layers[-1], nn.Tanh) or not isinstance(layers[-2], nn.Linear):
        return False
    body = layers[:-2]
    shaped = all(isinstance(m, nn.Linear if i % 2 == 0 else nn.SiLU) for i, m in enumerate(body)) and len(body) % 2 == 0
    return (
        shaped
        and field.message is None
        and not field.fleet_prior_robots
        and (not field.unicycle_prior or field.channels == 3)
        and (
            features is None
            or ((field.latent, field.channels) == (4, 3) and features.heading and not features.idle_gain)
        )
        and not torch.is_autocast_enabled(device_type)
    )


def _fused_features(field: VectorField, features: PathFeatures) -> bool:
    """Whether the fused product computes ``features`` itself: the heading's, on latent 4 and 3 channels."""
    return (field.latent, field.channels) == (4, 3) and features.heading and not features.idle_gain


def fused_spec(field: VectorField, features: PathFeatures | None, batch: int) -> FusedSpec:
    """The :class:`FusedSpec` of a field and its features for ``batch`` rows (``N = B R``)."""
    c0 = s0 = None
    v_gain = w_gain = 0.0
    if features is not None:
        c0, s0 = features.c0.reshape(batch), features.s0.reshape(batch)
        v_gain, w_gain = float(features.v_gain), float(features.w_gain)
    return FusedSpec(field.latent, field.channels, float(field.scale), field.unicycle_prior, c0, s0, v_gain, w_gain)


def fused_product(
    spec: FusedSpec,
    z: torch.Tensor,
    dx: torch.Tensor,
    offset: torch.Tensor,
    first_weight: torch.Tensor,
    params: list[torch.Tensor],
) -> torch.Tensor:
    """``(*batch, L)``: ``f(z) dx`` (see the module docstring).

    Args:
        spec: :func:`fused_spec`.
        z: ``(*batch, L)`` latents; dx: ``(*batch, C)`` the path derivative at the evaluation time.
        offset: the first layer's bias plus its constant inputs' part, ``(H,)`` or ``(*batch, H)``.
        first_weight: ``(H, L [+ 6])`` the first layer's weight columns of ``z`` and the path features.
        params: the other linear layers' weights and biases in order ``[W1, b1, ..., W_last, b_last]``.
    """
    out = _FusedProduct.apply(spec, z, dx, offset, first_weight, *params)
    assert isinstance(out, torch.Tensor)
    return out


class _FusedProduct(torch.autograd.Function):
    @staticmethod
    def forward(ctx: Any, spec: FusedSpec, z: torch.Tensor, dx: torch.Tensor, offset: torch.Tensor, *weights):
        shape = z.shape
        zf = z.reshape(-1, spec.latent)
        d = dx.reshape(-1, spec.channels)
        rows = zf.shape[0]
        heading: tuple[torch.Tensor, ...] = ()
        x = zf
        if spec.c0 is not None:
            assert spec.s0 is not None
            heading = heading_terms(spec.c0, spec.s0, zf[:, 2], zf[:, 3])
            _, _, _, c, s, _, _, c4, s4 = heading
            timed = torch.stack((d[:, 1] * spec.v_gain, d[:, 2] * spec.w_gain, c, s, c4, s4), dim=-1)
            x = torch.cat((zf, timed.to(zf.dtype)), dim=-1)
        first_weight, params = weights[0], weights[1:]
        off = offset if offset.ndim == 1 else offset.reshape(rows, -1)
        inputs, pre = [x], []
        a = torch.addmm(off, x, first_weight.t())
        for i in range(0, len(params), 2):
            pre.append(a)
            h = nn.functional.silu(a)
            inputs.append(h)
            a = torch.addmm(params[i + 1], h, params[i].t())
        o = torch.tanh(a)
        m = o.view(rows, spec.latent, spec.channels)
        if spec.scale != 1.0:
            m = m * spec.scale
        y = torch.bmm(m, d.unsqueeze(-1)).squeeze(-1)
        if spec.unicycle:
            y = y + unicycle_product(zf, d)
        ctx.spec, ctx.shape, ctx.dx_shape, ctx.offset_shape = spec, shape, dx.shape, offset.shape
        ctx.n_pre = len(pre)
        ctx.save_for_backward(zf, d, o, first_weight, *params, *inputs, *pre, *heading)
        return y.view(shape)

    @staticmethod
    @once_differentiable  # the saved activations carry no graph: a double backward raises instead of lying
    def backward(ctx: Any, grad: torch.Tensor):
        spec: FusedSpec = ctx.spec
        saved = ctx.saved_tensors
        zf, d, o = saved[0], saved[1], saved[2]
        n_params = 2 * ctx.n_pre
        first_weight = saved[3]
        params = saved[4 : 4 + n_params]
        rest = saved[4 + n_params :]
        inputs, pre, heading = rest[: ctx.n_pre + 1], rest[ctx.n_pre + 1 : 2 * ctx.n_pre + 1], rest[2 * ctx.n_pre + 1 :]
        rows = zf.shape[0]
        g = grad.reshape(rows, spec.latent)
        m = o.view(rows, spec.latent, spec.channels)
        if spec.scale != 1.0:
            m = m * spec.scale
        grad_d = torch.bmm(g.unsqueeze(1), m).squeeze(1)  # (N, C): sum_l g_l m_lc
        grad_o = (g.unsqueeze(-1) * d.unsqueeze(1)).view(rows, -1)
        if spec.scale != 1.0:
            grad_o = grad_o * spec.scale
        grad_a = torch.ops.aten.tanh_backward(grad_o, o)
        grad_params: list[torch.Tensor | None] = [None] * n_params
        for layer in range(ctx.n_pre - 1, -1, -1):  # the linear layers after the first, last one first
            w = params[2 * layer]
            grad_params[2 * layer] = grad_a.t() @ inputs[layer + 1]
            grad_params[2 * layer + 1] = grad_a.sum(0)
            grad_a = torch.ops.aten.silu_backward(grad_a @ w, pre[layer])
        grad_first = grad_a.t() @ inputs[0]
        grad_offset = None
        if ctx.needs_input_grad[3]:
            grad_offset = grad_a.sum(0) if len(ctx.offset_shape) == 1 else grad_a.view(ctx.offset_shape)
        grad_x = grad_a @ first_weight
        grad_z = grad_x[:, : spec.latent].clone()
        if heading:
            grad_f = grad_x[:, spec.latent :]
            grad_d = grad_d.clone()
            grad_d[:, 1] += grad_f[:, 0] * spec.v_gain
            grad_d[:, 2] += grad_f[:, 1] * spec.w_gain
            n, uc, us, c, s, c2, s2, _, _ = heading
            assert spec.c0 is not None and spec.s0 is not None
            g_c4, g_s4 = grad_f[:, 4], grad_f[:, 5]
            g_c2 = 2 * (g_c4 * c2 + g_s4 * s2)
            g_s2 = 2 * (g_s4 * c2 - g_c4 * s2)
            g_c = grad_f[:, 2] + 2 * (g_c2 * c + g_s2 * s)
            g_s = grad_f[:, 3] + 2 * (g_s2 * c - g_c2 * s)
            g_uc = g_c * spec.c0 + g_s * spec.s0
            g_us = g_s * spec.c0 - g_c * spec.s0
            radial = g_uc * uc + g_us * us  # the normalisation removes the radial part
            grad_z[:, 2] += (g_uc - radial * uc) / n
            grad_z[:, 3] += (g_us - radial * us) / n
        if spec.unicycle:
            if not heading:
                grad_d = grad_d.clone()
            grad_z[:, 2] += g[:, 0] * d[:, 1] + g[:, 3] * d[:, 2]
            grad_z[:, 3] += g[:, 1] * d[:, 1] - g[:, 2] * d[:, 2]
            grad_d[:, 1] += g[:, 0] * zf[:, 2] + g[:, 1] * zf[:, 3]
            grad_d[:, 2] += g[:, 3] * zf[:, 2] - g[:, 2] * zf[:, 3]
        grad_dx = grad_d.view(ctx.dx_shape) if ctx.needs_input_grad[2] else None
        return None, grad_z.view(ctx.shape), grad_dx, grad_offset, grad_first, *grad_params
