"""The history encoder: a robot's recent past as a context vector its vector field sees.

An initial pose says nothing about a robot's own odometry (its speed scale, its gyro bias, how it
slips); its last minute of logged poses beside its logged odometry does. The encoder reads the
``history_s`` seconds before the window plus the initial state (``t = -Hh .. 0``) and, for each
one-second step between two logged samples, compares what the robot did with what its odometry
said:

- the step's motion in the frame of its first pose, ``(dx, dy, dtheta)``, scaled by the train
  stds ``v_std`` and ``omega_std`` (at 1 Hz a displacement per step is a speed);
- the odometry's trapezoid mean over the step, ``(v, omega)``, and the residuals
  ``dx - v dt`` and ``dtheta - omega dt`` (scale and bias errors are the residuals' correlation with
  the odometry, which the per-step MLP can form);

a per-step MLP, a mean over the steps whose two samples were both logged (a robot whose segment
began recently has fewer; none gives a zero context and a zero "coverage" input), and a second MLP
give ``(B, R, K)``. With ``correction`` a third MLP, zero at initialisation, also gives each robot
an odometry correction ``(v scale, omega scale, omega bias)`` that the model applies to the
window's controls before it builds the control path: the calibration a robot's history reveals,
learnt end to end (a model with it starts exactly as the one without). With ``calibrate`` the
controls are first corrected by each robot's odometry calibration fitted on the same history
(:mod:`pincode.model.online_calibration`, a ridge fit toward the fleet's calibration of the train
days, which the encoder stores as ``prior``); the fit's deviation from the prior and its evidence
are inputs of the MLPs too, and a learnt correction refines it. Only samples before ``t = 0`` and the initial state
itself are read, never the
window's future (tested by shifting the future).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from pincode.core.angles import wrap_angle
from pincode.core.errors import DataError
from pincode.model.mlp import mlp, zero_last
from pincode.model.online_calibration import fit_recent, step_pairs
from pincode.model.pooled_silu import pooled_silu_sum

STEP_FEATURES = 7
"""Per-step inputs: ``dx, dy, dtheta, v, omega, dx - v dt, dtheta - omega dt`` (scaled)."""


def recent(history: torch.Tensor, initial_pose: torch.Tensor, initial_controls: torch.Tensor) -> torch.Tensor:
    """``(B, R, Hh + 1, 5)``: ``history (B, R, Hh, 5)`` followed by the initial state (``(B, R, 3)`` pose and
    ``(B, R, 2)`` controls at ``t = 0``)."""
    now = torch.cat((initial_pose, initial_controls), dim=-1).unsqueeze(2).to(history.dtype)
    return torch.cat((history, now), dim=2)


def history_steps(
    history: torch.Tensor,
    initial_pose: torch.Tensor,
    initial_controls: torch.Tensor,
    dt_s: float,
    v_std: float,
    omega_std: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-step features and their validity.

    Args:
        history: ``(B, R, Hh, 5)`` logged ``x, y, theta, v, omega`` at ``t = -Hh .. -1`` (NaN: not logged).
        initial_pose: ``(B, R, 3)`` at ``t = 0``; initial_controls: ``(B, R, 2)`` at ``t = 0``.
        dt_s: sample spacing [s]; v_std, omega_std: train stds [m/s, rad/s].

    Returns:
        ``(B, R, Hh, STEP_FEATURES)`` features (zero where invalid) and ``(B, R, Hh)`` bool validity.
    """
    return _step_features(recent(history, initial_pose, initial_controls), dt_s, v_std, omega_std)


def _step_features(seq: torch.Tensor, dt_s: float, v_std: float, omega_std: float) -> tuple[torch.Tensor, torch.Tensor]:
    a, b, valid = step_pairs(seq)
    dxs, dys = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    c, s = torch.cos(a[..., 2]), torch.sin(a[..., 2])
    dx, dy = c * dxs + s * dys, -s * dxs + c * dys
    dth = wrap_angle(b[..., 2] - a[..., 2])
    v = 0.5 * (a[..., 3] + b[..., 3])
    w = 0.5 * (a[..., 4] + b[..., 4])
    sv, sw = v_std * dt_s, omega_std * dt_s
    feats = torch.stack(
        (dx / sv, dy / sv, dth / sw, v * dt_s / sv, w * dt_s / sw, (dx - v * dt_s) / sv, (dth - w * dt_s) / sw), dim=-1
    )
    feats = torch.where(valid.unsqueeze(-1), feats, torch.zeros_like(feats))
    return feats, valid


def pooled_mean(step: nn.Sequential, feats: torch.Tensor, weight: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The mean of ``step(feats)`` over the steps with weight 1, and the number of such steps.

    Args:
        step: an MLP ending in an ``nn.Linear`` (:func:`~pincode.model.mlp.mlp`).
        feats: ``(B, R, Hh, F)`` per-step inputs; weight: ``(B, R, Hh)`` 1 for a logged step, 0 otherwise.

    Returns:
        ``(B, R, out)`` the mean (zero for a robot with no logged step) and ``(B, R, 1)`` the count.

    The last layer is affine, so the mean commutes with it: the hidden activations are pooled first
    (one batched product over the steps; for a Linear + SiLU body, chunked in one autograd function,
    :mod:`pincode.model.pooled_silu`) and the last layer runs once per robot instead of once per step.
    The same function as pooling the MLP's outputs, to float rounding (``tests/model/test_history_encoder.py``);
    at the demo's 300 s a training step 1.2x faster at 60 s (docs/training.md).
    """
    last = step[-1]
    if not isinstance(last, nn.Linear):
        raise TypeError(f"pooled_mean needs an MLP ending in nn.Linear, got {type(last).__name__}")
    count = weight.sum(dim=-1, keepdim=True)  # (B, R, 1)
    first = step[0]
    if _fusable(step, feats, weight):  # Linear + SiLU + Linear: the first two chunked in one function
        assert isinstance(first, nn.Linear)
        summed = pooled_silu_sum(feats, weight, first.weight, first.bias)
    else:
        summed = (weight.unsqueeze(-2) @ step[:-1](feats)).squeeze(-2)  # (B, R, hidden)
    logged = count.clamp_max(1.0)  # 1 where a step was logged: the bias enters the mean once
    mean = nn.functional.linear(summed / count.clamp_min(1.0), last.weight) + last.bias * logged
    return mean, count


def _fusable(step: nn.Sequential, feats: torch.Tensor, weight: torch.Tensor) -> bool:
    """Whether :func:`pooled_silu_sum` computes ``step[:-1]``'s pooled sum: a Linear then SiLU, inputs
    without gradient, autocast off (bf16 runs the plain ops)."""
    return (
        len(step) == 3
        and isinstance(step[0], nn.Linear)
        and isinstance(step[1], nn.SiLU)
        and not (feats.requires_grad or weight.requires_grad)
        and feats.shape[2] > 0
        and not torch.is_autocast_enabled(feats.device.type)
    )


PoolSteps = Callable[[nn.Sequential, torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
"""``(step MLP, feats (B, R, Hh, F), weight (B, R, Hh)) -> (mean (B, R, out), count (B, R, 1))``."""

MAX_LOG_SCALE = 0.5
"""The correction's speed and turn-rate scales lie in ``exp(+-0.5)`` (0.61 .. 1.65)."""
MAX_BIAS_STDS = 0.5
"""The correction's turn-rate bias lies within ``+-0.5 omega_std``."""


class HistoryEncoder(nn.Module):
    """``(history, initial state) -> (B, R, K)`` context (see the module docstring).

    Args:
        history_s: seconds of history read (the last ``history_s`` of what is given).
        hidden: width of the MLPs; features: K, the context width.
        v_std, omega_std: train stds [m/s, rad/s] that scale the inputs.
        correction: also learn the per-robot odometry correction (:meth:`correct`).
        calibrate: fit the robot's odometry calibration on its history (it enters the summary).
        calibrate_controls: with ``calibrate``, :meth:`correct` also applies that fit to the controls
            (False: the fit is context only, for controls that are not odometry: plan references).
    """

    prior: torch.Tensor  # the buffer registered in __init__

    def __init__(
        self,
        history_s: int,
        hidden: int,
        features: int,
        v_std: float,
        omega_std: float,
        correction: bool = False,
        calibrate: bool = False,
        calibrate_controls: bool = True,
    ) -> None:
        super().__init__()
        self.history_s, self.features = history_s, features
        self.v_std, self.omega_std = float(v_std), float(omega_std)
        self.calibrate = calibrate
        self.calibrate_controls = calibrate_controls
        width = hidden + 1 + (4 if calibrate else 0)
        self.step = mlp(STEP_FEATURES, hidden, hidden, 2)
        self.pool: PoolSteps = pooled_mean
        """How :meth:`summary` averages ``step`` over the logged steps (:func:`pooled_mean`; the training
        bench swaps in its per-step reference, :func:`pincode.bench.training_before.per_step_mean`)."""
        self.head = mlp(width, hidden, features, 2, final=nn.Tanh())
        self.correction = mlp(width, hidden, 3, 2, final=nn.Tanh()) if correction else None
        if self.correction is not None:
            zero_last(self.correction)
        self.register_buffer("prior", torch.tensor([1.0, 1.0, 0.0]))
        """``(3,)`` the fleet's ``(v scale, omega scale, gyro bias [rad/s])`` the online fit shrinks toward."""

    def set_prior(self, v_scale: float, omega_scale: float, gyro_bias_radps: float) -> None:
        """Store the fleet calibration of the train days (``pincode.data.calibration``) as the prior."""
        with torch.no_grad():
            self.prior.copy_(torch.tensor([v_scale, omega_scale, gyro_bias_radps], dtype=self.prior.dtype))

    def summary(
        self, history: torch.Tensor, initial_pose: torch.Tensor, initial_controls: torch.Tensor, dt_s: float
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The per-robot summary the MLPs read, and the online calibration (None without ``calibrate``).

        Returns:
            ``(B, R, hidden + 1 [+ 4])``: the pooled step features, the share of seconds logged and,
            with ``calibrate``, the fit's deviation from the prior (in scale units and ``omega_std``)
            and ``log1p`` of its moving steps; and the ``(B, R, 3)`` fit ``(a, b, c)``.
        """
        seq = recent(history[:, :, history.shape[2] - self.history_s :], initial_pose, initial_controls)
        feats, valid = _step_features(seq, dt_s, self.v_std, self.omega_std)
        weight = valid.to(feats.dtype)
        pooled, count = self.pool(self.step, feats, weight)
        parts = [pooled, count / self.history_s]
        fit = None
        if self.calibrate:
            fit, moving = fit_recent(seq, self.prior, dt_s)
            fit = fit.detach()
            parts += [
                (fit[..., :2] - self.prior[:2]),
                ((fit[..., 2] - self.prior[2]) / self.omega_std).unsqueeze(-1),
                torch.log1p(moving.to(pooled.dtype)).unsqueeze(-1) / 5.0,
            ]
        return torch.cat(parts, dim=-1), fit

    def forward(
        self, history: torch.Tensor, initial_pose: torch.Tensor, initial_controls: torch.Tensor, dt_s: float
    ) -> torch.Tensor:
        """``history (B, R, >= history_s, 5)`` -> ``(B, R, K)`` (uses its last ``history_s`` samples)."""
        return self.head(self.summary(history, initial_pose, initial_controls, dt_s)[0])

    def correct(self, summary: torch.Tensor, fit: torch.Tensor | None, controls: torch.Tensor) -> torch.Tensor:
        """``controls (B, R, T, 2)`` corrected for each robot's odometry error.

        First by the online ``fit`` (``v a``, ``omega b + c``; none without ``calibrate`` or with
        ``calibrate_controls`` False), then by the
        learnt correction (identity at initialisation): ``v' = v exp(s_v)``, ``omega' = omega exp(s_w) + b``
        with ``|s| <= MAX_LOG_SCALE`` and ``|b| <= MAX_BIAS_STDS * omega_std``, per robot.
        """
        v, w = controls[..., 0], controls[..., 1]
        if fit is not None and self.calibrate_controls:
            v = v * fit[..., 0:1]
            w = w * fit[..., 1:2] + fit[..., 2:3]
        if self.correction is not None:
            c = self.correction(summary)  # (B, R, 3) in (-1, 1)
            v = v * torch.exp(MAX_LOG_SCALE * c[..., 0:1])
            w = w * torch.exp(MAX_LOG_SCALE * c[..., 1:2]) + MAX_BIAS_STDS * self.omega_std * c[..., 2:3]
        return torch.stack((v, w), dim=-1)


def history_summary(
    encoder: HistoryEncoder,
    history: torch.Tensor | None,
    initial_pose: torch.Tensor,
    initial_controls: torch.Tensor,
    dt_s: float,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """:meth:`HistoryEncoder.summary` of a forecast's ``history``, after checking it (PINCoDE and the
    ``*_full`` learned baselines).

    Args:
        encoder: the model's history encoder.
        history: ``(B, R, Hh, 5)`` logged ``x, y, theta, v, omega`` at ``t = -Hh .. -1`` (NaN: not logged),
            ``Hh >= encoder.history_s``; None: nothing logged (a new robot), every step masked.
        initial_pose: ``(B, R, 3)``; initial_controls: ``(B, R, 2)`` at ``t = 0``; dt_s: spacing [s].

    Raises:
        DataError: ``history`` of the wrong shape (naming the shape expected and the one given).
    """
    need = encoder.history_s
    if history is None:
        history = torch.full((*initial_pose.shape[:2], need, 5), float("nan"), device=initial_pose.device)
    if (
        history.ndim != 4
        or history.shape[:2] != initial_pose.shape[:2]
        or history.shape[-1] != 5
        or history.shape[2] < need
    ):
        raise DataError(
            f"history must be (batch, robot, >= {need}, 5) matching initial_pose "
            f"{tuple(initial_pose.shape[:2])}, got {tuple(history.shape)}"
        )
    return encoder.summary(history.float(), initial_pose.float(), initial_controls.float(), dt_s)


def history_needed_s(model) -> int:
    """Seconds of history ``model.forecast`` needs (0 for every model without a history encoder)."""
    return int(getattr(model, "history_s", 0) or 0)


def standing_history(model, pose0: torch.Tensor) -> dict[str, torch.Tensor]:
    """``{"history": ...}`` for a model that reads the robots' past (``history_s > 0``), else ``{}``:
    each robot standing at its initial pose ``(B, R, 3)`` for ``history_s`` s (the benches' stand-in for
    a logged past; the encoder's cost does not depend on the values)."""
    need = history_needed_s(model)
    if not need:
        return {}
    b, r, _ = pose0.shape
    still = torch.cat((pose0, torch.zeros(b, r, 2, dtype=pose0.dtype)), dim=-1)
    return {"history": still.unsqueeze(2).expand(b, r, need, 5).contiguous()}


def reads_plan_context(model) -> bool:
    """Whether ``model.forecast`` reads a ``plan_context`` (a model built with one,
    :attr:`~pincode.model.config.ModelConfig.plan_context`)."""
    return bool(getattr(model, "plan_context_features", 0))


def history_kwargs(batch, plan_context: bool = False) -> dict[str, torch.Tensor]:
    """The keywords for ``forecast`` from a batch: ``history`` when the batch carries it, and with
    ``plan_context`` (for a model that :func:`reads_plan_context`) the batch's ``plan_context`` when it has one."""
    out = {} if batch.history is None else {"history": batch.history}
    if plan_context and batch.plan_context is not None:
        out["plan_context"] = batch.plan_context
    return out
