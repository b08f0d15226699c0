"""``f(t, z) X'(t)`` in one call, for a solver that evaluates the path derivative itself (:class:`FixedRK4`).

The same function as ``(field(t, z) @ X'(t)[..., None])[..., 0]`` with :class:`BoundField`'s
inputs, arranged so that each RK4 evaluation does less:

- the inputs that do not change over the horizon (the history context, ``BoundField.constant``)
  enter the first linear layer once per solve: ``W [z, timed, c] + b = W_zt [z, timed] + (W_c c + b)``,
  so an evaluation multiplies ``4 + 6`` input columns instead of ``4 + 6 + K`` and appends nothing;
- the unicycle prior's product is written out: ``U(z) X' = (cos dD, sin dD, -sin dTheta, cos dTheta)``
  (:func:`~pincode.model.vector_field.unicycle_field`) instead of a ``(L, C)`` matrix of stacks;
- where :func:`~pincode.model.fused_field.fused_applies` (the per_robot field in fp32), one
  evaluation is one autograd node with a hand-written backward (:mod:`pincode.model.fused_field`).

Float rounding differs (the sums run in another order); ``tests/model/test_fixed_rk4.py`` holds
the forecasts, losses and gradients within 1e-5 of plain torchcde's, history models included.
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.model.fused_field import FusedSpec, fused_applies, fused_product, fused_spec
from pincode.model.packed_mlp import packed_mlp
from pincode.model.vector_field import (
    BoundField,
    PathFeatures,
    VectorField,
    fleet_unicycle_field,
    unicycle_product,
)


class FieldProduct:
    """``product(z, dx) -> (*batch, L)``: a bound field's ``f(z) @ dx`` (see the module docstring).

    Built once per solve (the constant inputs' part of the first layer is computed here, under autograd).

    Args:
        field: the vector field; it must have no interaction term (:func:`field_product` checks).
        features: the per-time path features (None: the field reads only ``z``).
        constant: ``(*batch, K)`` inputs that are the same at every time, the field's last ``K`` inputs.
    """

    def __init__(self, field: VectorField, features: PathFeatures | None, constant: torch.Tensor | None) -> None:
        first = field.net[0]
        if not isinstance(first, nn.Linear):
            raise TypeError(f"FieldProduct needs a field MLP starting with nn.Linear, got {type(first).__name__}")
        k = 0 if constant is None else constant.shape[-1]
        n_var = first.in_features - k
        self.field, self.features = field, features
        self.first_weight = first.weight[:, :n_var]  # (H, n_var): sliced once, its gradient summed once
        self.weight_t = self.first_weight.t()
        self.offset = (
            first.bias if constant is None else nn.functional.linear(constant, first.weight[:, n_var:], first.bias)
        )
        self.rest = field.net[1:]
        self.fused = fused_applies(field, features, first.weight.device.type)
        self.params = [t for m in list(field.net)[1:] if isinstance(m, nn.Linear) for t in (m.weight, m.bias)]
        self.spec: FusedSpec | None = None
        self.reads_z_alone = features is None and constant is None  # the MLP's input is z: packable whole

    def __call__(self, z: torch.Tensor, dx: torch.Tensor) -> torch.Tensor:
        """``z (*batch, L)``, ``dx (*batch, C)`` (``X'`` at the evaluation time) -> ``(*batch, L)``."""
        field = self.field
        if self.reads_z_alone:
            flat = z.reshape(-1, field.latent)
            packed = packed_mlp(field.net, flat)
            if packed is not None:  # inference: oneDNN with packed weights (pincode.model.packed_mlp)
                return self._product(z, packed(flat).view(*z.shape[:-1], field.latent, field.channels), dx)
        if self.fused and not torch.is_autocast_enabled(z.device.type):
            if self.spec is None:
                self.spec = fused_spec(field, self.features, z.shape[:-1].numel())
            return fused_product(self.spec, z, dx, self.offset, self.first_weight, self.params)
        inputs = z
        if self.features is not None:
            inputs = torch.cat((z, self.features.at_controls(dx, z).to(z.dtype)), dim=-1)
        batch = z.shape[:-1]
        flat = inputs.reshape(-1, inputs.shape[-1])
        offset = self.offset if self.offset.ndim == 1 else self.offset.reshape(flat.shape[0], -1)
        hidden = torch.addmm(offset, flat, self.weight_t)
        return self._product(z, self.rest(hidden).view(*batch, field.latent, field.channels), dx)

    def _product(self, z: torch.Tensor, matrix: torch.Tensor, dx: torch.Tensor) -> torch.Tensor:
        """``(scale matrix + priors(z)) dx`` for the MLP's output ``matrix`` ``(*batch, L, C)``."""
        field = self.field
        if field.scale != 1.0:
            matrix = matrix * field.scale
        out = (matrix @ dx.unsqueeze(-1)).squeeze(-1)
        if field.unicycle_prior:
            return out + unicycle_product(z, dx)
        if field.fleet_prior_robots:
            return out + (fleet_unicycle_field(z, field.fleet_prior_robots) @ dx.unsqueeze(-1)).squeeze(-1)
        return out


def field_product(field: nn.Module) -> FieldProduct | None:
    """The :class:`FieldProduct` of a :class:`BoundField` for one solve, or None where it does not apply
    (another kind of field, or a vector field with an interaction term: the solver then multiplies the
    field's matrix itself)."""
    if not isinstance(field, BoundField) or field.field.message is not None or field.context is not None:
        return None
    constant = field.constant
    first = field.field.net[0]
    dtype = first.weight.dtype if isinstance(first, nn.Linear) else torch.float32
    return FieldProduct(field.field, field.features, None if constant is None else constant.to(dtype))
