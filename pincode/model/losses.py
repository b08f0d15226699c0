"""The physics-informed forecasting loss ``W_pred L_pred + W_uni L_uni + W_acc L_acc``.

All terms are means (so they do not grow with the horizon or the fleet) in SI units:

- ``L_pred``: over ``t >= 1``, squared position error [m^2] plus squared wrapped heading error [rad^2];
- ``L_uni``: forward differences of the predicted trajectory against the unicycle model driven by
  the reference controls, ``((x_{t+1}-x_t)/dt - v_t cos th_t)^2 + (... sin ...)^2 + (wrap(th_{t+1}-th_t)/dt - w_t)^2``
  with the *predicted* heading ``th_t`` [(m/s)^2, (rad/s)^2];
- ``L_acc``: squared change of predicted speed ``|p_{t+1}-p_t| / dt`` between steps, divided by dt [(m/s^2)^2].

Used by PINCoDE and by every trainable baseline (anything with ``forecast``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import torch

from pincode.core.angles import wrap_angle

SPEED_EPS = 1e-6
"""Added under the square root of the speed so its gradient stays finite at standstill [m^2/s^2]."""


@dataclass(frozen=True)
class LossWeights:
    """Weights of the three terms (1, 10, 10 in the paper)."""

    pred: float = 1.0
    """Weight of L_pred."""
    uni: float = 10.0
    """Weight of L_uni."""
    acc: float = 10.0
    """Weight of L_acc."""
    pred_loss: str = "mse"
    """``mse`` or ``distance`` (:func:`prediction_loss`)."""
    physics_rule: str = "euler"
    """``euler`` or ``trapezoid`` (:func:`unicycle_residual`)."""


DISTANCE_EPS = 1e-6
"""Added under the square root of the position error of ``pred_loss = "distance"`` [m^2]."""


RELATIVE_FLOOR_M = 1e-2
"""Smallest per-step unicycle error a ``relative`` loss divides by [m] (and [rad] for the heading)."""


def prediction_loss(
    pred: torch.Tensor, target: torch.Tensor, kind: str = "mse", controls: torch.Tensor | None = None, dt_s: float = 1.0
) -> torch.Tensor:
    """L_pred of ``(B, R, T, 3)`` poses over ``t >= 1`` (t = 0 is given).

    ``mse``: squared position error [m^2] + squared wrapped heading error [rad^2];
    ``distance``: Euclidean position error [m] + absolute wrapped heading error [rad] (what ADE averages;
    every second weighs alike instead of the last ones dominating); ``position``: the Euclidean position
    error alone [m] (ADE itself: a forecast may hedge where a robot goes without paying for its heading);
    ``relative`` (needs ``controls`` ``(B, R, T, 2)``): each step's mean position and heading error
    divided by the unicycle's on the same batch at that step (detached), averaged over the steps, so
    that 5 s counts as much as 60 s and a ratio of 1 means "as good as the unicycle" [dimensionless].
    """
    p, q = pred[:, :, 1:], target[:, :, 1:]
    position = ((p[..., :2] - q[..., :2]) ** 2).sum(-1)
    heading = wrap_angle(p[..., 2] - q[..., 2])
    if kind == "relative":
        from pincode.core.unicycle import integrate_unicycle  # the reference the errors are scaled by

        if controls is None:
            raise ValueError("pred_loss = relative needs the controls (the unicycle's error scales each step)")
        with torch.no_grad():
            uni = integrate_unicycle(target[:, :, 0], controls, dt_s)[:, :, 1:]
            uni_pos = torch.linalg.vector_norm(uni[..., :2] - q[..., :2], dim=-1).mean(dim=(0, 1))
            uni_head = wrap_angle(uni[..., 2] - q[..., 2]).abs().mean(dim=(0, 1))
        dist = torch.sqrt(position + DISTANCE_EPS).mean(dim=(0, 1))  # (T-1,)
        head = heading.abs().mean(dim=(0, 1))
        return (dist / uni_pos.clamp_min(RELATIVE_FLOOR_M) + head / uni_head.clamp_min(RELATIVE_FLOOR_M)).mean()
    if kind == "distance":
        return (torch.sqrt(position + DISTANCE_EPS) + heading.abs()).mean()
    if kind == "position":
        return torch.sqrt(position + DISTANCE_EPS).mean()
    return (position + heading**2).mean()


def unicycle_residual(poses: torch.Tensor, controls: torch.Tensor, dt_s: float, rule: str = "euler") -> torch.Tensor:
    """``(B, R, T-1, 3)`` residual of the steps of ``poses`` against the unicycle [m/s, m/s, rad/s].

    ``poses``: ``(B, R, T, 3)``; ``controls``: ``(B, R, T, 2)`` reference ``v, omega``.
    ``euler``: forward differences against ``v_t cos th_t``; zero on a trajectory integrated by
    forward Euler. ``trapezoid``: each step's chord against the trapezoid-averaged controls
    ``(u_t + u_{t+1}) / 2`` along the mid heading, shortened by ``sinc(dth / 2)`` (an arc's chord):
    zero on the exact unicycle with constant controls in each step, as the control path integrates.
    """
    x, y, th = poses[..., 0], poses[..., 1], poses[..., 2]
    if rule == "trapezoid":
        v = 0.5 * (controls[..., :-1, 0] + controls[..., 1:, 0])
        w = 0.5 * (controls[..., :-1, 1] + controls[..., 1:, 1])
        dth = wrap_angle(th[..., 1:] - th[..., :-1])
        mid = th[..., :-1] + 0.5 * dth
        chord = v * torch.special.sinc(dth / (2 * torch.pi))  # torch's sinc is sin(pi x) / (pi x)
        rx = (x[..., 1:] - x[..., :-1]) / dt_s - chord * torch.cos(mid)
        ry = (y[..., 1:] - y[..., :-1]) / dt_s - chord * torch.sin(mid)
        return torch.stack((rx, ry, dth / dt_s - w), dim=-1)
    v, w = controls[..., :-1, 0], controls[..., :-1, 1]
    th0 = th[..., :-1]
    rx = (x[..., 1:] - x[..., :-1]) / dt_s - v * torch.cos(th0)
    ry = (y[..., 1:] - y[..., :-1]) / dt_s - v * torch.sin(th0)
    rth = wrap_angle(th[..., 1:] - th0) / dt_s - w
    return torch.stack((rx, ry, rth), dim=-1)


def unicycle_loss(poses: torch.Tensor, controls: torch.Tensor, dt_s: float, rule: str = "euler") -> torch.Tensor:
    """L_uni: mean squared :func:`unicycle_residual`, summed over the three channels."""
    return (unicycle_residual(poses, controls, dt_s, rule) ** 2).sum(-1).mean()


def acceleration_loss(poses: torch.Tensor, dt_s: float) -> torch.Tensor:
    """L_acc of ``(B, R, T, 3)`` poses (needs T >= 3; 0 otherwise)."""
    if poses.shape[2] < 3:
        return poses.new_zeros(())
    step = poses[:, :, 1:, :2] - poses[:, :, :-1, :2]
    speed = torch.sqrt((step**2).sum(-1) + SPEED_EPS) / dt_s
    return (((speed[..., 1:] - speed[..., :-1]) / dt_s) ** 2).mean()


def forecast_losses(
    pred: torch.Tensor, target: torch.Tensor, controls: torch.Tensor, dt_s: float, weights: LossWeights
) -> dict[str, torch.Tensor]:
    """Every term and the weighted total: ``{"loss", "pred", "uni", "acc"}`` (scalars, fp32).

    The terms are returned detached (for logging); a term with weight 0 is left out of the total.
    """
    pred = pred.float()
    terms = {
        "pred": prediction_loss(pred, target.float(), weights.pred_loss, controls.float(), dt_s),
        "uni": unicycle_loss(pred, controls.float(), dt_s, weights.physics_rule),
        "acc": acceleration_loss(pred, dt_s),
    }
    # sum()'s start 0 widens the type; a Tensor whenever a weight is > 0 (ModelConfig requires one)
    total = cast(
        torch.Tensor,
        sum(w * terms[k] for k, w in (("pred", weights.pred), ("uni", weights.uni), ("acc", weights.acc)) if w > 0),
    )
    return {"loss": total, **{k: v.detach() for k, v in terms.items()}}


def weights_of(config) -> LossWeights:
    """The :class:`LossWeights` of a ``ModelConfig`` (``w_pred``, ``w_uni``, ``w_acc``)."""
    return LossWeights(
        config.w_pred,
        config.w_uni,
        config.w_acc,
        getattr(config, "pred_loss", "mse"),
        getattr(config, "physics_rule", "euler"),
    )
