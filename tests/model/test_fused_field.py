"""The hand-written field evaluation: its backward is the derivative of its forward (float64 gradcheck),
and it gives the autograd path's values and gradients in float32."""

import pytest
import torch

from pincode.model.field_product import FieldProduct
from pincode.model.fused_field import fused_applies, fused_product, fused_spec
from pincode.model.vector_field import PathFeatures, VectorField


def _field(dtype, features: bool, scale: float = 2.0, unicycle: bool = True, constant: int = 3) -> tuple:
    torch.manual_seed(0)
    extra = (6 if features else 0) + constant
    field = VectorField(4, 3, 8, 2, scale=scale, unicycle_prior=unicycle, extra_features=extra).to(dtype)
    b, r = 2, 3
    theta0 = torch.rand(b, r, dtype=dtype) * 6
    path = PathFeatures(theta0, 5.0, 0.5, 0.3) if features else None
    const = torch.randn(b, r, constant, dtype=dtype, requires_grad=True) if constant else None
    z = torch.randn(b, r, 4, dtype=dtype, requires_grad=True)
    dx = torch.randn(b, r, 3, dtype=dtype, requires_grad=True)
    return field, path, const, z, dx


@pytest.mark.parametrize(
    "features, scale, unicycle, constant",
    [(True, 2.0, True, 3), (False, 1.0, True, 0), (True, 1.0, False, 0), (False, 2.0, False, 2)],
    ids=["demo", "no_features", "features_no_prior", "constant_only"],
)
def test_the_backward_is_the_derivative_of_the_forward(features, scale, unicycle, constant):
    """Pass: torch.autograd.gradcheck in float64 of z, dx, the first layer's offset and weight and every
    other layer's weight and bias (finite differences against the hand-written backward)."""
    field, path, const, z, dx = _field(torch.float64, features, scale, unicycle, constant)
    assert fused_applies(field, path)
    product = FieldProduct(field, path, const)
    spec = fused_spec(field, path, 6)
    params = [p.detach().clone().requires_grad_(True) for p in product.params]
    first = product.first_weight.detach().clone().requires_grad_(True)
    offset = product.offset.detach().clone().requires_grad_(True)

    def f(z, dx, offset, first, *params):
        return fused_product(spec, z, dx, offset, first, list(params))

    assert torch.autograd.gradcheck(f, (z, dx, offset, first, *params), eps=1e-6, atol=1e-7)


def test_same_values_and_gradients_as_the_autograd_path():
    """Pass: float32, the demo's kind of field (heading features, unicycle prior, a history context):
    the fused evaluation and the autograd one agree within 1e-5 in the output and in the gradients of
    z, dx, the context and every field parameter."""
    results = []
    for fused in (True, False):
        field, path, const, z, dx = _field(torch.float32, True)
        product = FieldProduct(field, path, const)
        product.fused = fused
        out = product(z, dx)
        (out * torch.linspace(-1, 2, 4)).sin().sum().backward()
        grads = [z.grad, dx.grad, const.grad] + [p.grad for p in field.parameters()]
        results.append((out.detach(), grads))
    (out, grads), (ref, ref_grads) = results
    torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-6)
    assert len(grads) == len(ref_grads) and all(g is not None for g in ref_grads)
    for g, r in zip(grads, ref_grads):
        torch.testing.assert_close(g, r, rtol=1e-5, atol=1e-6)


def test_used_only_where_it_computes_the_same_function():
    """Pass: not under autocast (bf16 runs the autograd path), not with the joint fleet prior, not with an
    interaction term, not for a field whose MLP is not Linear/SiLU ending in Tanh."""
    field, path, *_ = _field(torch.float32, True)
    assert fused_applies(field, path)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert not fused_applies(field, path)
    assert not fused_applies(VectorField(8, 5, 8, 2, fleet_prior_robots=2), None)
    assert not fused_applies(VectorField(4, 3, 8, 2, interaction_features=4), None)
    other = VectorField(4, 3, 8, 2)
    other.net[1] = torch.nn.ReLU()
    assert not fused_applies(other, None)


def test_under_autocast_the_product_takes_the_autograd_path_and_a_double_backward_refuses():
    """Pass: inside bf16 autocast a FieldProduct's forward and backward run (the autograd path, not the
    fused one, whose saved activations would be bf16); a double backward through the fused node raises
    instead of dropping its second-order terms."""
    field, path, const, z, dx = _field(torch.float32, True)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = FieldProduct(field, path, const)(z, dx)
    out.float().sum().backward()
    assert z.grad is not None and torch.isfinite(z.grad).all()
    field, path, const, z, dx = _field(torch.float32, True)
    (grad_z,) = torch.autograd.grad(FieldProduct(field, path, const)(z, dx).sum(), z, create_graph=True)
    with pytest.raises(RuntimeError, match="does not require grad|once_differentiable"):
        grad_z.sum().backward()
