"""The reference reader: a robot's whole known reference over the horizon, read before the CDE integrates it.

A plan's reference is the intended motion, not a reading of the motion: a robot standing with a plan
often starts a few seconds before the plan's reading says, slows before a stop the reference takes
as a step, and what follows the end of a plan (the reference at rest) differs from a planned stop.
PINCoDE's field reads only the controls *at* each instant (``X'(t)``), so it cannot anticipate.
Every reference of a known-at-t0 forecast is known at the start, so the whole horizon may be read:
the reader is a small non-causal dilated 1-D convolution over each robot's reference sequence
(``v / v_std``, ``omega / omega_std``, ``t / time_scale_s``, whether the reference moves again later and how
long it has rested, and the robot's history context where the model has one, :func:`reader_features`)
that returns a bounded correction of every sample:

    v'_k = v_k + 2 v_std tanh(o_k,v),    omega'_k = omega_k + 2 omega_std tanh(o_k,omega)

Its last layer is zero at initialisation, so a model with a reader starts exactly as the one
without (a model trained without one fine-tunes into it unchanged at step 0). The padding
replicates the first and last samples (a moving robot is not at rest before ``t = 0``). It reads
nothing a ``*_full`` learned baseline does not (the reference sequence, the history context); only
its look-ahead is an architectural choice (the TCN baselines are causal).
"""

from __future__ import annotations

import torch
from torch import nn

from pincode.model.control_path import idle_after_motion, moving_samples

READER_KERNEL = 5
"""Taps of each convolution."""
READER_DILATIONS = (1, 2, 4)
"""Dilations of the hidden convolutions: with 5 taps a receptive field of 29 samples (14 s either side at 1 Hz)."""
MAX_CORRECTION_STDS = 2.0
"""Bound of the correction, in train stds of ``v`` and ``omega``."""
READER_FEATURES = 5
"""Per-step inputs: ``v / v_std``, ``omega / omega_std``, ``t / time_scale_s``, motion ahead, time at rest."""


def reader_features(
    controls: torch.Tensor,
    dt_s: float,
    v_std: float,
    omega_std: float,
    time_scale_s: float,
    given: torch.Tensor | None = None,
) -> torch.Tensor:
    """``(B * R, READER_FEATURES, T)`` per-step inputs, functions of the reference alone.

    ``v / v_std``, ``omega / omega_std``, ``t / time_scale_s``; ``ahead``: 1 while the reference moves at
    this sample or any later one (0 after its last motion: the plans known at the start end there, or a
    final stop), and ``rest``: the time since the reference last moved (since ``t = 0`` when it has not),
    ``/ time_scale_s``. The last two reach the whole horizon, beyond the convolutions' receptive field.

    Args:
        controls: ``(B, R, T, 2)`` reference ``v, omega`` [m/s, rad/s]; dt_s: spacing [s].
        given: ``(B, R, T, 2)`` the reference as given, before any correction, from which ``ahead`` and
            ``rest`` are read (a learnt turn-rate bias would make every corrected sample move); None:
            ``controls``.
    """
    b, r, t, _ = controls.shape
    scaled = controls / controls.new_tensor([v_std, omega_std])
    steps = torch.arange(t, dtype=controls.dtype, device=controls.device)
    times = (steps * (dt_s / time_scale_s)).expand(b, r, t)
    given = controls if given is None else given.to(controls.dtype)
    ahead = 1.0 - idle_after_motion(given)
    moving = moving_samples(given)  # (B, R, T)
    last = torch.cummax(torch.where(moving, steps, torch.zeros_like(steps)), dim=-1).values
    rest = (steps - last) * (dt_s / time_scale_s)
    seq = torch.cat((scaled, torch.stack((times, ahead, rest), dim=-1)), dim=-1)  # (B, R, T, 5)
    return seq.reshape(b * r, t, READER_FEATURES).transpose(1, 2)


class ReferenceReader(nn.Module):
    """Corrects each robot's known reference from the whole sequence (identity at initialisation).

    Args:
        width: channels of the hidden convolutions.
        v_std, omega_std: train stds of the controls [m/s, rad/s] (input scale and correction bound).
        time_scale_s: time normalisation of the time channel [s].
        context_features: width ``K`` of the per-robot context appended to every step (0: none).
    """

    def __init__(
        self, width: int, v_std: float, omega_std: float, time_scale_s: float, context_features: int = 0
    ) -> None:
        super().__init__()
        self.v_std, self.omega_std, self.time_scale_s = float(v_std), float(omega_std), float(time_scale_s)
        self.context_features = context_features
        layers: list[nn.Module] = []
        channels = READER_FEATURES + context_features
        for dilation in READER_DILATIONS:
            layers += [
                nn.Conv1d(
                    channels,
                    width,
                    READER_KERNEL,
                    dilation=dilation,
                    padding=dilation * (READER_KERNEL - 1) // 2,
                    padding_mode="replicate",
                ),
                nn.SiLU(),
            ]
            channels = width
        out = nn.Conv1d(width, 2, 1)
        with torch.no_grad():
            out.weight.zero_()
            out.bias.zero_()  # type: ignore[union-attr]  # Conv1d has a bias unless built without one
        self.net = nn.Sequential(*layers, out)

    def forward(
        self,
        controls: torch.Tensor,
        dt_s: float,
        context: torch.Tensor | None = None,
        given: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """``(B, R, T, 2)`` corrected ``v, omega`` [m/s, rad/s].

        Args:
            controls: ``(B, R, T, 2)`` the reference ``v, omega`` over the horizon [m/s, rad/s].
            dt_s: sample spacing [s].
            context: ``(B, R, K)`` per-robot context (the history encoder's), required when the reader
                was built with ``context_features = K > 0``, ignored otherwise.
            given: ``(B, R, T, 2)`` the reference before any correction (:func:`reader_features`); None:
                ``controls``.
        """
        b, r, t, _ = controls.shape
        x = reader_features(controls.float(), dt_s, self.v_std, self.omega_std, self.time_scale_s, given)
        if self.context_features:
            if context is None or context.shape != (b, r, self.context_features):
                got = None if context is None else tuple(context.shape)
                raise ValueError(f"the reference reader needs a ({b}, {r}, {self.context_features}) context, got {got}")
            x = torch.cat((x, context.float().reshape(b * r, -1, 1).expand(-1, -1, t)), dim=1)
        o = self.net(x).transpose(1, 2).reshape(b, r, t, 2)  # (B, R, T, 2)
        bound = o.new_tensor([MAX_CORRECTION_STDS * self.v_std, MAX_CORRECTION_STDS * self.omega_std])
        return controls.float() + bound * torch.tanh(o)
