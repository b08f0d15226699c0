"""The typed batch every model, baseline, loss and metric reads (trajdata-style).

A window of ``W`` seconds holds ``W + 1`` samples at 1 Hz, ``t = 0 .. W``. A horizon prefix of
``H`` seconds is ``t = 0 .. H``: the initial state at ``t = 0`` and ``H`` steps to forecast.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from pincode.core.channels import DT_S


@dataclass(frozen=True)
class WindowBatch:
    """A batch of fleet windows.

    Attributes:
        poses: ``(batch, robot, time, 3)`` float32 ground-truth ``x, y, theta`` [m, m, rad] at 1 Hz,
            ``time = horizon_s + 1``; ``poses[:, :, 0]`` is the initial state.
        controls: ``(batch, robot, time, 2)`` float32 reference ``v, omega`` [m/s, rad/s] at the
            same instants (the logged odometry, as a proxy for MPC references).
        window_id: ``(batch,)`` int64 ids into the dataset's window index.
        dt_s: sample spacing in seconds (1.0).
        history: ``(batch, robot, history_s, 5)`` float32 or None: each robot's logged
            ``x, y, theta, v, omega`` at ``t = -history_s .. -1`` (the recent past before the window;
            NaN where the log has no sample). Only batches read for a model with a history encoder carry it.
        plan_coverage: ``(batch, robot)`` float32 or None: in a batch of known-at-t0 inputs
            (``inputs="known"``), the share of the horizon a plan known at the start covers, in ``[0, 1]``.
        plan_context: ``(batch, robot, PLAN_CONTEXT_FEATURES)`` float32 or None: what the plans known at
            the start say of each robot's plan end (:mod:`pincode.data.plan_context`), in a batch of a
            dataset with plans; None: not read.
    """

    poses: torch.Tensor
    controls: torch.Tensor
    window_id: torch.Tensor
    dt_s: float = DT_S
    history: torch.Tensor | None = None
    plan_coverage: torch.Tensor | None = None
    plan_context: torch.Tensor | None = None

    def __post_init__(self) -> None:
        if self.poses.ndim != 4 or self.poses.shape[-1] != 3:
            raise ValueError(f"poses must be (batch, robot, time, 3), got {tuple(self.poses.shape)}")
        if self.controls.shape[:3] != self.poses.shape[:3] or self.controls.shape[-1] != 2:
            raise ValueError(
                f"controls must be (batch, robot, time, 2) matching poses {tuple(self.poses.shape[:3])}, "
                f"got {tuple(self.controls.shape)}"
            )
        if self.history is not None and (
            self.history.ndim != 4 or self.history.shape[:2] != self.poses.shape[:2] or self.history.shape[-1] != 5
        ):
            raise ValueError(
                f"history must be (batch, robot, history_s, 5) matching poses {tuple(self.poses.shape[:2])}, "
                f"got {tuple(self.history.shape)}"
            )
        if self.plan_context is not None and (
            self.plan_context.ndim != 3 or self.plan_context.shape[:2] != self.poses.shape[:2]
        ):
            raise ValueError(
                f"plan_context must be (batch, robot, features) matching poses {tuple(self.poses.shape[:2])}, "
                f"got {tuple(self.plan_context.shape)}"
            )

    @property
    def initial_pose(self) -> torch.Tensor:
        """``(batch, robot, 3)`` pose at ``t = 0``."""
        return self.poses[:, :, 0]

    @property
    def horizon_s(self) -> int:
        """Seconds forecast beyond the initial state."""
        return self.poses.shape[2] - 1

    def prefix(self, horizon_s: int) -> "WindowBatch":
        """The first ``horizon_s`` seconds (``horizon_s + 1`` samples); refuses a longer horizon."""
        if horizon_s > self.horizon_s:
            raise ValueError(f"horizon {horizon_s} s is longer than the batch's {self.horizon_s} s")
        n = horizon_s + 1
        return WindowBatch(
            self.poses[:, :, :n],
            self.controls[:, :, :n],
            self.window_id,
            self.dt_s,
            self.history,
            self.plan_coverage,
            self.plan_context,
        )

    def windows(self, index) -> "WindowBatch":
        """The windows ``index`` (a slice or index tensor over the batch axis), history included."""
        history = self.history[index] if self.history is not None else None
        coverage = self.plan_coverage[index] if self.plan_coverage is not None else None
        context = self.plan_context[index] if self.plan_context is not None else None
        return WindowBatch(
            self.poses[index], self.controls[index], self.window_id[index], self.dt_s, history, coverage, context
        )

    def to(self, device: torch.device | str, dtype: torch.dtype | None = None) -> "WindowBatch":
        """The same batch on ``device`` (and float dtype, if given)."""
        return WindowBatch(
            self.poses.to(device=device, dtype=dtype or self.poses.dtype),
            self.controls.to(device=device, dtype=dtype or self.controls.dtype),
            self.window_id.to(device),
            self.dt_s,
            None if self.history is None else self.history.to(device=device, dtype=dtype or self.history.dtype),
            None if self.plan_coverage is None else self.plan_coverage.to(device),
            None if self.plan_context is None else self.plan_context.to(device=device, dtype=dtype or torch.float32),
        )
