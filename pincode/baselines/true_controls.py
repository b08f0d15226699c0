"""Diagnostic ``unicycle_true_controls``: the unicycle on the simulator's noise-free controls.

Evaluation only, simulated lakes only, never a model input. Each window's logged controls are
replaced by the true ``(v, omega)`` of its robots at the same whole seconds (recomputed from the
``[simulate]`` config that wrote the logs, :func:`pincode.sim.truth.true_day_1hz`) and integrated by
:func:`~pincode.core.unicycle.integrate_unicycle` from the logged initial pose, as the plain
unicycle is. Its ADE is the floor of what better odometry (a calibration, a robot's history) can
buy; what stays is 1 Hz sampling of accelerations and turns, and the localisation noise and jumps of
the logged poses the forecasts are scored against.

Before forecasting, each batch's logged initial poses are compared with the simulator's true poses
at the window starts: a dataset from another lake, seed or fleet is refused instead of scored.
"""

from __future__ import annotations

import datetime as dt
from typing import TYPE_CHECKING

import numpy as np
import torch

from pincode.baselines.window_lookup import known_window_ids
from pincode.core.errors import DataError
from pincode.core.unicycle import check_forecast_inputs, integrate_unicycle

if TYPE_CHECKING:
    from pincode.data.calibration import IndexColumns
    from pincode.data.loader import Dataset
    from pincode.sim.config import SimConfig

DAY_S = 86400
MATCH_TOLERANCE_M = 1.0
"""Median distance [m] between logged and true initial positions above which a batch is refused:
localisation noise is centimetres and jumps are rare, another fleet or seed is metres off."""


class TrueControlsUnicycle:
    """The unicycle on the simulator's true controls (the ``forecast_windows`` entry point).

    Args:
        sim_config: the ``[simulate]`` config that wrote the lake.
        index: the dataset's window index (window id -> start second and robot ids of each slot).
        dataset_id: named in errors.
    """

    name = "unicycle_true_controls"

    def __init__(self, sim_config: "SimConfig", index: "IndexColumns", dataset_id: str = "?") -> None:
        from pincode.sim.writer import robot_names

        self.sim_config = sim_config
        self.dataset_id = dataset_id
        names = robot_names(sim_config.robots)
        robot_of = {name: i for i, name in enumerate(names)}
        unknown = [r for r in index.robots if r not in robot_of]
        if unknown:
            raise DataError(
                f"{self.name}: dataset {dataset_id} has robots {unknown[:5]} that the [simulate] config "
                f"({sim_config.robots} robots, {names[0]}..{names[-1]}) never simulated: this diagnostic "
                "needs the profile whose [simulate] table wrote the lake"
            )
        size = int(index.window_id.max()) + 1 if index.window_id.size else 0
        self._start_s = np.full(size, -1, dtype=np.int64)
        self._start_s[index.window_id] = index.start_s
        sim_index = np.asarray([robot_of[r] for r in index.robots], dtype=np.int64)
        self._robots = np.full((size, index.robot_code.shape[1]), -1, dtype=np.int64)
        self._robots[index.window_id] = sim_index[index.robot_code] if index.robot_code.size else -1
        start = sim_config.start_date
        self._epoch0_s = int(dt.datetime(start.year, start.month, start.day, tzinfo=dt.timezone.utc).timestamp())
        self._days: dict[int, np.ndarray] = {}

    @classmethod
    def for_dataset(cls, dataset: "Dataset", sim_config: "SimConfig") -> "TrueControlsUnicycle":
        """The diagnostic for an opened dataset (its ``index.parquet`` names every window's robots)."""
        from pincode.data.calibration import read_window_index

        index = read_window_index(dataset)
        if index is None:
            raise DataError(
                f"{cls.name}: dataset {dataset.id} has no index.parquet (window start times and robot ids); "
                "rebuild it with `pincode dataset build`"
            )
        return cls(sim_config, index, dataset.id)

    def _day(self, day_index: int) -> np.ndarray:
        """``(robots, 86400, 5)`` truth of one day, computed once."""
        from pincode.sim.truth import true_day_1hz

        if day_index not in self._days:
            if day_index < 0:
                raise DataError(
                    f"{self.name}: dataset {self.dataset_id} has windows before the [simulate] start "
                    f"{self.sim_config.start}: not the profile that wrote the lake"
                )
            self._days[day_index] = true_day_1hz(self.sim_config, day_index)
        return self._days[day_index]

    def truth(self, window_id: torch.Tensor, robots: int, steps: int) -> np.ndarray:
        """``(batch, robot, steps, 5)`` true ``x, y, theta, v, omega`` of each slot at ``t = 0 .. steps - 1`` s.

        Raises:
            DataError: a window id the index does not know, or a window with fewer robots.
        """
        wid = known_window_ids(window_id, self._start_s, self.name, f"of dataset {self.dataset_id}")
        if robots > self._robots.shape[1]:
            raise DataError(f"{self.name}: the batch has {robots} robots, the index lists {self._robots.shape[1]}")
        seconds = self._start_s[wid][:, None] + np.arange(steps)[None, :] - self._epoch0_s  # (batch, steps)
        day = seconds // DAY_S
        second = seconds - day * DAY_S
        sim_robot = self._robots[wid, :robots]  # (batch, robot)
        out = np.empty((wid.shape[0], robots, steps, 5))
        for d in np.unique(day):
            truth = self._day(int(d))
            b, k = np.nonzero(day == d)
            out[b, :, k] = truth[sim_robot[b], second[b, k][:, None]]  # (pairs, robot, 5)
        return out

    def forecast(self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
        """Refused: the true controls need each window's robots and start (see :meth:`forecast_windows`)."""
        raise DataError(f"{self.name} needs the window ids (forecast_windows): it reads the simulator's truth")

    def forecast_windows(
        self, initial_pose: torch.Tensor, controls: torch.Tensor, dt_s: float, window_id: torch.Tensor
    ) -> torch.Tensor:
        """``(batch, robot, time, 3)`` poses: the unicycle on the true controls from the logged initial pose.

        Args:
            initial_pose: ``(batch, robot, 3)`` logged pose at ``t = 0`` [m, m, rad].
            controls: ``(batch, robot, time, 2)`` logged controls (only their shape is used).
            dt_s: sample spacing [s]; must be 1 (the truth is read at whole seconds).
            window_id: ``(batch,)`` global window ids (rows of ``index.parquet``).

        Raises:
            DataError: ``dt_s`` not 1, an unknown window, or logged initial poses more than
                :data:`MATCH_TOLERANCE_M` (median) from the simulator's: another lake or config.
        """
        check_forecast_inputs(initial_pose, controls, dt_s)
        if abs(dt_s - 1.0) > 1e-9:
            raise DataError(f"{self.name}: the truth is read at whole seconds, dt_s must be 1, got {dt_s}")
        batch, robots, steps = controls.shape[:3]
        truth = self.truth(window_id, robots, steps)
        offset = np.hypot(*(truth[:, :, 0, :2] - initial_pose[..., :2].detach().cpu().double().numpy()).T)
        median = float(np.median(offset))
        if median > MATCH_TOLERANCE_M:
            raise DataError(
                f"{self.name}: the logged initial poses of dataset {self.dataset_id} are a median {median:.2f} m "
                f"from the simulator's true poses (tolerance {MATCH_TOLERANCE_M} m): the lake was not written by "
                f"this [simulate] config (seed {self.sim_config.seed}, {self.sim_config.robots} robots, start "
                f"{self.sim_config.start}); pass the profile that simulated it"
            )
        true_controls = torch.from_numpy(truth[..., 3:]).to(device=controls.device, dtype=controls.dtype)
        return integrate_unicycle(initial_pose, true_controls, dt_s)
