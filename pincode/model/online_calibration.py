"""Each robot's odometry calibration fitted on its own recent past, in the model (batched, torch).

The same three numbers as :mod:`pincode.data.calibration` (``v' = a v``, ``omega' = b omega + c``)
and the same step equations and gross gates, but fitted per robot and window on the ``Hh`` seconds
of history before the start, as a ridge regression toward a prior (the fleet's calibration of the
train days, which the model stores):

- distance: ``a = (sum ds * v_dt + l_a a0) / (sum v_dt^2 + l_a)``;
- heading: ``(b, c)`` from ``dtheta ~ b omega_dt + c dt`` with the prior ``diag(l_b, l_c)`` toward
  ``(b0, c0)``, a 2 x 2 solve.

``l_a = l_b = 0.01 PRIOR_STEPS``, ``l_c = PRIOR_STEPS`` [s^2]: the prior weighs like ``PRIOR_STEPS``
seconds of bias-only evidence and about 16 moving seconds of scale evidence (a moving step has
``v_dt^2`` about 0.25 m^2). A robot that stood still keeps the prior scales and gets its gyro bias
from its standing seconds, which is where the bias shows. Measured on the demo's val day (every
24th window, unicycle on the corrected controls, ADE@5 / ADE@60 s): no correction 0.0638 / 1.103 m;
the fleet calibration 0.0633 / 1.005; this fit on 60 s of history 0.0585 / 0.983, on 300 s 0.0578 /
0.972, on 600 s 0.0576 / 0.969; the per-robot calibration of the train days 0.057 / 0.939; of the prior strengths 20,
100 and 400,
400 was best at every length (``python -m pincode.bench.history_calibration --dataset DS``).
"""

from __future__ import annotations

import torch

from pincode.core.angles import wrap_angle
from pincode.data.calibration import HEADING_GATE_RAD, LENGTH_GATE_FACTOR, LENGTH_GATE_M, MOVING_OMEGA, MOVING_V

PRIOR_STEPS = 400.0
"""Strength of the ridge prior (see the module docstring)."""


def step_pairs(seq: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The one-second steps of ``seq (B, R, S, 5)``: ``(first, second, valid)``, ``(B, R, S - 1, 5)`` twice
    (zero where a sample is not logged) and ``(B, R, S - 1)`` bool, both samples logged."""
    a, b = seq[:, :, :-1], seq[:, :, 1:]
    valid = torch.isfinite(a).all(-1) & torch.isfinite(b).all(-1)
    keep = valid.unsqueeze(-1)
    return torch.where(keep, a, torch.zeros_like(a)), torch.where(keep, b, torch.zeros_like(b)), valid


def fit_recent(
    seq: torch.Tensor, prior: torch.Tensor, dt_s: float, prior_steps: float = PRIOR_STEPS
) -> tuple[torch.Tensor, torch.Tensor]:
    """Ridge fit of ``(a, b, c)`` per robot on its recent samples.

    Args:
        seq: ``(B, R, S, 5)`` ``x, y, theta, v, omega`` at 1 Hz ending at the start (NaN: not logged).
        prior: ``(3,)`` the prior ``(a0, b0, c0)`` [-, -, rad/s].
        dt_s: sample spacing [s].
        prior_steps: strength of the prior (:data:`PRIOR_STEPS`).

    Returns:
        ``(B, R, 3)`` the fit, and ``(B, R)`` the number of usable moving steps (evidence for the scales).
    """
    a_, b_, ok = step_pairs(seq)
    dtheta = wrap_angle(b_[..., 2] - a_[..., 2])
    mid = a_[..., 2] + 0.5 * dtheta
    dx, dy = b_[..., 0] - a_[..., 0], b_[..., 1] - a_[..., 1]
    ds = dx * torch.cos(mid) + dy * torch.sin(mid)
    v_avg, w_avg = 0.5 * (a_[..., 3] + b_[..., 3]), 0.5 * (a_[..., 4] + b_[..., 4])
    omega_dt = w_avg * dt_s
    v_dt = v_avg * dt_s * torch.sinc(dtheta / (2 * torch.pi))  # torch.sinc(x) = sin(pi x) / (pi x)
    v_max = torch.maximum(a_[..., 3].abs(), b_[..., 3].abs())
    ok = (
        ok
        & (wrap_angle(dtheta - omega_dt).abs() <= HEADING_GATE_RAD)
        & (torch.hypot(dx, dy) <= LENGTH_GATE_FACTOR * v_max * dt_s + LENGTH_GATE_M)
    )
    w = ok.to(seq.dtype)
    moving = (((v_avg.abs() > MOVING_V) | (w_avg.abs() > MOVING_OMEGA)) & ok).sum(-1)
    a0, b0, c0 = prior[0], prior[1], prior[2]
    la, lb, lc = 0.01 * prior_steps, 0.01 * prior_steps, prior_steps
    a = ((w * ds * v_dt).sum(-1) + la * a0) / ((w * v_dt * v_dt).sum(-1) + la)
    # heading: [[sxx + lb, sx], [sx, n dt^2 + lc]] [b, c dt]^T... solved with c in rad/s (regressor dt)
    sxx = (w * omega_dt * omega_dt).sum(-1) + lb
    sx1 = (w * omega_dt * dt_s).sum(-1)
    s11 = (w * dt_s * dt_s).sum(-1) + lc
    rx = (w * omega_dt * dtheta).sum(-1) + lb * b0
    r1 = (w * dt_s * dtheta).sum(-1) + lc * c0
    det = sxx * s11 - sx1 * sx1
    b = (rx * s11 - sx1 * r1) / det
    c = (sxx * r1 - sx1 * rx) / det
    return torch.stack((a, b, c), dim=-1), moving
