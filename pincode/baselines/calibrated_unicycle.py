"""Baselines ``calibrated_unicycle`` and ``calibrated_unicycle_per_robot``: the unicycle on corrected odometry.

The logged controls are corrected by an :class:`~pincode.data.calibration.OdometryCalibration`
(``v' = a v``, ``omega' = b omega + c``, fitted on the train split, see
:mod:`pincode.data.calibration`) and integrated by
:func:`~pincode.core.unicycle.integrate_unicycle`. The fleet-wide baseline applies one
``(a, b, c)`` to every robot; the per-robot one looks up each slot's robot id from the window index
and applies that robot's own fit (the fleet's for a robot with too little training data or never
seen). Knowing the robots needs the window ids, so the per-robot entry point is
:meth:`CalibratedUnicycleForecaster.forecast_windows`; plain ``forecast`` (the ``forecast(initial_pose,
controls, dt_s)`` contract, no window ids) uses the fleet fit.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import torch

from pincode.baselines.window_lookup import known_window_ids
from pincode.core.errors import DataError
from pincode.core.unicycle import check_forecast_inputs, integrate_unicycle
from pincode.data.calibration import FleetCalibration, load_or_fit_calibration, window_robot_ids

if TYPE_CHECKING:
    from pincode.data.loader import Dataset


class CalibratedUnicycleForecaster:
    """The unicycle integrated on calibrated odometry (no learning beyond three numbers per robot).

    Args:
        calibration: the fleet and per-robot fits.
        per_robot: use each robot's own fit in :meth:`forecast_windows` (name
            ``calibrated_unicycle_per_robot``); False: the fleet fit everywhere (``calibrated_unicycle``).
        robot_ids: global window id -> robot id (str) of each slot, as in ``index.parquet``; needed
            for per-robot forecasts (without it every robot gets the fleet fit).
    """

    def __init__(
        self, calibration: FleetCalibration, per_robot: bool, robot_ids: Mapping[int, Sequence[str]] | None = None
    ) -> None:
        self.calibration = calibration
        self.per_robot = bool(per_robot)
        self.name = "calibrated_unicycle_per_robot" if self.per_robot else "calibrated_unicycle"
        self._codes: np.ndarray | None = None  # (max window id + 1, slots) row into _params; -1: unknown window
        self._slots: np.ndarray | None = None  # (max window id + 1,) slots listed for the window
        fleet = calibration.fleet.as_tuple()
        rows = [fleet]
        if self.per_robot and robot_ids:
            row_of = {}
            for robot, cal in sorted(calibration.per_robot.items()):
                row_of[robot] = len(rows)
                rows.append(cal.as_tuple())
            size = max(int(w) for w in robot_ids) + 1
            width = max(len(ids) for ids in robot_ids.values())
            self._codes = np.full((size, width), -1, dtype=np.int64)
            self._slots = np.full(size, -1, dtype=np.int64)
            for w, ids in robot_ids.items():
                self._codes[int(w), : len(ids)] = [row_of.get(str(r), 0) for r in ids]
                self._slots[int(w)] = len(ids)
        self._params = torch.tensor(rows, dtype=torch.float64)  # (1 + robots, 3): a, b, c; row 0 is the fleet

    @classmethod
    def for_dataset(cls, dataset: "Dataset", per_robot: bool, min_steps: int = 600) -> "CalibratedUnicycleForecaster":
        """The baseline for ``dataset``: its stored (or freshly fitted) calibration and, for the
        per-robot one, every window's robot ids from ``index.parquet``."""
        calibration = load_or_fit_calibration(dataset, min_steps=min_steps)
        return cls(calibration, per_robot, window_robot_ids(dataset) if per_robot else None)

    def window_params(self, window_id: torch.Tensor, robots: int) -> torch.Tensor:
        """``(batch, robot, 3)`` float64 ``a, b, c`` of each slot of windows ``window_id (batch,)``.

        Raises:
            DataError: a window id the index does not know, or a window with another robot count.
        """
        batch = int(window_id.shape[0])
        if not self.per_robot or self._codes is None:
            return self._params[0].expand(batch, robots, 3)
        assert self._slots is not None  # set together with _codes
        wid = known_window_ids(window_id, self._slots, self.name, "it was built with (another dataset?)")
        if (self._slots[wid] != robots).any():
            raise DataError(
                f"{self.name}: the window index lists {sorted(set(self._slots[wid].tolist()))} robots per "
                f"window, the batch has {robots}"
            )
        return self._params[torch.from_numpy(self._codes[wid, :robots])]

    @staticmethod
    def _corrected(controls: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """``controls (B, R, T, 2)`` corrected by ``params (B, R, 3)`` (a, b, c)."""
        p = params.to(device=controls.device, dtype=controls.dtype)
        a, b, c = p[..., 0:1], p[..., 1:2], p[..., 2:3]  # (B, R, 1): broadcast over time
        return torch.stack((a * controls[..., 0], b * controls[..., 1] + c), dim=-1)

    def forecast(self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
        """``(batch, robot, time, 3)`` poses with the **fleet** calibration (robots unknown here).

        ``initial_pose (batch, robot, 3)`` [m, m, rad], ``controls (batch, robot, time, 2)`` logged
        ``v, omega`` [m/s, rad/s] at spacing ``dt_s`` [s].
        """
        check_forecast_inputs(initial_pose, controls, dt_s)
        return integrate_unicycle(initial_pose, self.calibration.fleet.apply(controls), dt_s)

    def forecast_windows(
        self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float, window_id: torch.Tensor
    ) -> torch.Tensor:
        """``(batch, robot, time, 3)`` poses with each slot's own calibration (the per-robot entry point).

        Args:
            initial_pose: ``(batch, robot, 3)`` [m, m, rad].
            controls: ``(batch, robot, time, 2)`` logged ``v, omega`` [m/s, rad/s].
            dt_s: sample spacing [s].
            window_id: ``(batch,)`` global window ids (rows of ``index.parquet``).

        The fleet-wide baseline, or one built without robot ids, gives :meth:`forecast`'s result.
        """
        check_forecast_inputs(initial_pose, controls, dt_s)
        if window_id.ndim != 1 or window_id.shape[0] != initial_pose.shape[0]:
            raise DataError(f"window_id must be (batch,) = ({initial_pose.shape[0]},), got {tuple(window_id.shape)}")
        if not self.per_robot or self._codes is None:
            return self.forecast(initial_pose, controls, dt_s)
        params = self.window_params(window_id, initial_pose.shape[1])
        return integrate_unicycle(initial_pose, self._corrected(controls, params), dt_s)
