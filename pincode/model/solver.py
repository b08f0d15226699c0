"""The one interface through which the model integrates its latent CDE, and its torchcde backend.

``LatentSolver.integrate(field, z0, path) -> z``: solve ``dz = field(z) dX(t)`` from ``z0`` along the
control path, returning the latent at every knot of the path. Backends: this file's
:class:`TorchcdeRK4` (torchcde's ``cdeint``) and :class:`pincode.model.fixed_rk4.FixedRK4` (the same
numbers by hand, fewer kernels), chosen by ``ModelConfig.solver``.
"""

from __future__ import annotations

from typing import Protocol

import torch
import torchcde
from torch import nn

from pincode.model.control_path import ControlPath


class LatentSolver(Protocol):
    """Integrates a latent CDE along a control path."""

    def integrate(self, field: nn.Module, z0: torch.Tensor, path: ControlPath) -> torch.Tensor:
        """Solve the CDE.

        Args:
            field: ``field(t, z) -> (*batch, latent, C)`` with ``z`` of shape ``(*batch, latent)``.
            z0: ``(*batch, latent)`` initial latent.
            path: knots ``(*batch, T, C)`` at times ``(T,)``.

        Returns:
            ``(*batch, T, latent)``: the latent at every knot time (``z[..., 0, :] == z0``).
        """
        ...


def path_spline(field: nn.Module, z0: torch.Tensor, path: ControlPath) -> torchcde.CubicSpline:
    """The Hermite cubic spline (backward differences) of ``path``, after checking it fits ``z0``."""
    if path.values.shape[:-2] != z0.shape[:-1]:
        raise ValueError(f"path batch dims {tuple(path.values.shape[:-2])} do not match z0 {tuple(z0.shape)}")
    # The spline must be built and evaluated with the same t (else it silently uses [0, T-1]).
    coeffs = torchcde.hermite_cubic_coefficients_with_backward_differences(path.values, t=path.times)
    return torchcde.CubicSpline(coeffs, t=path.times)


class TorchcdeRK4:
    """torchcde backend: Hermite cubic spline with backward differences, fixed-step RK4, no adjoint.

    Args:
        step_s: RK4 step [s]. Always explicit: torchdiffeq's default would take ONE step over the
            whole interval.
    """

    def __init__(self, step_s: float) -> None:
        self.step_s = step_s

    def integrate(self, field: nn.Module, z0: torch.Tensor, path: ControlPath) -> torch.Tensor:
        spline = path_spline(field, z0, path)
        bind = getattr(field, "bind_spline", None)
        if bind is not None:  # a field that reads the current controls X'(t) (field_inputs = latent_controls)
            bind(spline)
        return torchcde.cdeint(
            X=spline, func=field, z0=z0, t=path.times, adjoint=False, method="rk4", options={"step_size": self.step_s}
        )
