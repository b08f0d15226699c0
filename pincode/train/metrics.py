"""Validation metrics the stages log: ADE per horizon of a forecaster beside the unicycle's.

ADE at horizon ``h`` is the mean over robots and ``t = 1 .. h`` of the position error [m] (the given
``t = 0`` is left out). The official evaluation (``pincode evaluate``) is in ``pincode.eval``;
these are the training-time numbers.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import torch

from pincode.data.batch import WindowBatch
from pincode.model.history import history_kwargs

DEFAULT_HORIZONS_S = (5, 10, 60, 120, 180, 240)


def displacement(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """``(B, R, T)`` position errors [m] of ``(B, R, T, 3)`` poses."""
    return torch.linalg.vector_norm(pred[..., :2].float() - target[..., :2].float(), dim=-1)


def limited(batches: Iterable[WindowBatch], max_windows: int) -> Iterator[WindowBatch]:
    """At most ``max_windows`` windows (0: all) of ``batches``."""
    seen = 0
    for batch in batches:
        if max_windows and seen >= max_windows:
            return
        take = batch.poses.shape[0] if not max_windows else min(batch.poses.shape[0], max_windows - seen)
        if take < batch.poses.shape[0]:
            batch = batch.windows(slice(0, take))
        seen += take
        yield batch


def ade_by_horizon(
    forecast, batches: Iterable[WindowBatch], horizons_s: Iterable[int], plan_context: bool = False
) -> dict[int, float]:
    """``{h: ADE@h [m]}`` of ``forecast(initial_pose, controls, dt_s)`` over ``batches`` (for ``h <= H``).

    A batch that carries history passes it as ``history=`` (only batches read for such a model do);
    ``plan_context`` (a model that reads it) passes the batches' ``plan_context=``.
    """
    sums: dict[int, float] = {}
    count = 0
    with torch.no_grad():
        for batch in batches:
            err = displacement(
                forecast(batch.initial_pose, batch.controls, batch.dt_s, **history_kwargs(batch, plan_context)),
                batch.poses,
            )
            for h in horizons_s:
                if h <= batch.horizon_s:
                    sums[h] = sums.get(h, 0.0) + float(err[:, :, 1 : h + 1].mean(dim=(1, 2)).sum())
            count += batch.poses.shape[0]
    return {h: s / max(count, 1) for h, s in sums.items()}


def unicycle_forecast(initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
    """The ``unicycle`` baseline (controls integrated from the initial pose, RK4)."""
    from pincode.core.unicycle import integrate_unicycle  # evaluation area; imported on use

    return integrate_unicycle(initial_pose, controls, dt_s)
