"""A hand-written fixed-grid RK4 backend: the same numbers as :class:`~pincode.model.solver.TorchcdeRK4`,
fewer kernels per step.

torchcde's ``cdeint(method="rk4", step_size=h)`` steps torchdiffeq's fixed grid ``0, h, 2h, ...``
(the last point moved onto the last knot) with the 3/8 rule (``rk4_alt_step_func``) and, at every
one of the four evaluations of a step, evaluates the spline's derivative ``X'(t)`` (a bucketize,
four gathers and a polynomial) before the field. The evaluation times do not depend on the
latent, so this backend evaluates ``X'`` at all ``4 S`` times of the ``S`` steps in one vectorised
call up front, then runs the steps with the same formulas. A field that reads the current
controls (``PathFeatures``) receives the precomputed ``X'(t)`` instead of evaluating the spline, and
a :class:`~pincode.model.vector_field.BoundField` without an interaction term is evaluated as one
product ``f(z) X'(t)`` (:mod:`pincode.model.field_product`: its constant inputs folded into the first
layer once per solve, the unicycle prior's product written out).

The grid, the stage times, the spline and the stage arithmetic are torchdiffeq's and torchcde's
own, op for op, so both backends agree to float rounding (``tests/model/test_fixed_rk4.py``:
forecasts, losses and gradients within 1e-5).
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.model.control_path import ControlPath
from pincode.model.field_product import field_product
from pincode.model.solver import path_spline

_ONE_THIRD = 1 / 3
_TWO_THIRDS = 2 / 3


def rk4_grid(times: torch.Tensor, step: float) -> torch.Tensor:
    """torchdiffeq's fixed grid over ``times`` ``(T,)``: ``t0 + k h``, the last point set to ``times[-1]``."""
    start, end = times[0], times[-1]
    n = torch.ceil((end - start) / step + 1).item()
    grid = torch.arange(0, n, dtype=times.dtype, device=times.device) * step + start
    grid[-1] = times[-1]
    return grid


def stage_times(grid: torch.Tensor) -> torch.Tensor:
    """``(S, 4)`` times of the four evaluations of each 3/8-rule step on ``grid`` ``(S + 1,)``."""
    t0, t1 = grid[:-1], grid[1:]
    dt = t1 - t0
    return torch.stack((t0, t0 + dt * _ONE_THIRD, t0 + dt * _TWO_THIRDS, t1), dim=-1)


class FixedRK4:
    """Fixed-step RK4 (the 3/8 rule) on a Hermite cubic spline with backward differences, no adjoint.

    Args:
        step_s: RK4 step [s]; the knots must lie on the grid ``0, step_s, 2 step_s, ...`` (they do for
            1 Hz knots and a step that divides 1 s; otherwise use :class:`TorchcdeRK4`, which
            interpolates between grid points).
    """

    def __init__(self, step_s: float) -> None:
        self.step_s = step_s

    def integrate(self, field: nn.Module, z0: torch.Tensor, path: ControlPath) -> torch.Tensor:
        """``(*batch, T, latent)``: the latent at every knot (see ``LatentSolver.integrate``)."""
        spline = path_spline(field, z0, path)
        grid = rk4_grid(path.times, self.step_s)
        knot_step = _knot_steps(grid, path.times)
        times = stage_times(grid)  # (S, 4)
        steps = times.shape[0]
        # (*batch, C) per stage, stage 4 k + j; one unbind, not 4 S slices: when the controls carry a
        # gradient (a learnt correction), each slice's backward would write a zero tensor of the whole
        # (*batch, 4 S, C) and copy its part in; unbind's backward stacks the stages' gradients once
        dxs = spline.derivative(times.reshape(-1)).unbind(-2)
        product = field_product(field)
        with_controls = getattr(field, "at_controls", None)

        def f(k: int, j: int, z: torch.Tensor) -> torch.Tensor:
            d = dxs[4 * k + j]
            if product is not None:
                return product(z, d)
            matrix = with_controls(times[k, j], z, d) if with_controls is not None else field(times[k, j], z)
            return (matrix @ d.unsqueeze(-1)).squeeze(-1)

        out = [z0]
        z = z0
        for k in range(steps):
            dt = grid[k + 1] - grid[k]
            k1 = f(k, 0, z)
            k2 = f(k, 1, z + dt * k1 * _ONE_THIRD)
            k3 = f(k, 2, z + dt * (k2 - k1 * _ONE_THIRD))
            k4 = f(k, 3, z + dt * (k1 - k2 + k3))
            z = z + (k1 + 3 * (k2 + k3) + k4) * dt * 0.125
            if k + 1 in knot_step:
                out.append(z)
        return torch.stack(out, dim=-2)


def _knot_steps(grid: torch.Tensor, times: torch.Tensor) -> set[int]:
    """Indices of the grid points that are the knots ``times[1:]``; ValueError if a knot is off the grid."""
    index = torch.searchsorted(grid, times[1:])
    hits = index.clamp(max=grid.numel() - 1)
    if not torch.equal(grid[hits], times[1:]):
        raise ValueError("FixedRK4 needs every knot on the RK4 grid (step_s must divide the sample spacing)")
    return set(hits.tolist())
