"""Training-step time of the two CDE backends on one model, interleaved in one process.

``pincode bench solvers [--profile P] [--batch B] [--horizon H] [--repeats N] [--threads T]``
prints, per backend (``ModelConfig.solver``: ``torchcde``, ``fixed_rk4``), the median seconds of one
forward + backward of the forecast loss on synthetic windows, windows per second, the loss (the same
for both up to float rounding) and the speedup over ``torchcde``. Same weights, same batch; the
backends take turns every repeat, so load drift on a shared machine hits both.
"""

from __future__ import annotations

import dataclasses
import time

import torch

from pincode.bench.inference import BENCH_STATS, synthetic_inputs
from pincode.model.config import SOLVERS, ModelConfig
from pincode.model.losses import weights_of
from pincode.model.pincode_model import PINCoDE
from pincode.train.objectives import ForecastObjective


def solver_step_times(
    config: ModelConfig, batch: int = 32, horizon_s: int = 60, repeats: int = 5
) -> dict[str, dict[str, float]]:
    """``{solver: {"median_s", "windows_per_s", "loss", "speedup"}}`` of one training step per backend of
    model ``config`` (a profile's ``[model]``; its own ``solver`` is replaced by each backend's)."""
    base = config
    pose0, controls, truth = synthetic_inputs(batch, base.n_robots, horizon_s)
    objectives = {}
    for solver in SOLVERS:
        torch.manual_seed(0)
        model = PINCoDE(dataclasses.replace(base, solver=solver), BENCH_STATS)
        model.freeze_autoencoder()
        objectives[solver] = ForecastObjective(model, weights_of(base))

    def step(solver: str) -> tuple[float, float]:
        objective = objectives[solver]
        objective.zero_grad()
        start = time.perf_counter()
        loss = objective(truth, controls, 1.0)["loss"]
        loss.backward()
        return time.perf_counter() - start, float(loss.detach())

    for solver in SOLVERS:  # warm-up
        step(solver)
    seconds: dict[str, list[float]] = {s: [] for s in SOLVERS}
    losses: dict[str, float] = {}
    for r in range(repeats):
        for solver in SOLVERS if r % 2 == 0 else SOLVERS[::-1]:
            dt, losses[solver] = step(solver)
            seconds[solver].append(dt)
    medians = {s: sorted(v)[len(v) // 2] for s, v in seconds.items()}
    return {
        s: {
            "median_s": medians[s],
            "windows_per_s": batch / medians[s],
            "loss": losses[s],
            "speedup": medians["torchcde"] / medians[s],
        }
        for s in SOLVERS
    }
