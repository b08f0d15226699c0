"""Training-step time of the two CDE backends on one model, interleaved in one process.

``python -m pincode.bench.solvers [PROFILE] [--batch B] [--horizon H] [--repeats N] [--threads T]``
prints, per backend (``ModelConfig.solver``: ``torchcde``, ``fixed_rk4``), the median seconds of one
forward + backward of the forecast loss on synthetic windows, windows per second, the loss (the same
for both up to float rounding) and the speedup over ``torchcde``. Same weights, same batch; the
backends take turns every repeat, so load drift on a shared machine hits both.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import torch

from pincode.bench.inference import BENCH_STATS, synthetic_inputs
from pincode.core.config import load_section
from pincode.model.config import SOLVERS, ModelConfig
from pincode.model.losses import weights_of
from pincode.model.pincode_model import PINCoDE
from pincode.train.objectives import ForecastObjective


def solver_step_times(
    profile: str = "demo", batch: int = 32, horizon_s: int = 60, repeats: int = 5, config: ModelConfig | None = None
) -> dict[str, dict[str, float]]:
    """``{solver: {"median_s", "windows_per_s", "loss", "speedup"}}`` of one training step per backend."""
    base = config or load_section(profile, "model", ModelConfig)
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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m pincode.bench.solvers", description=__doc__.splitlines()[0])
    parser.add_argument("profile", nargs="?", default="demo")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--horizon", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    result = solver_step_times(args.profile, args.batch, args.horizon, args.repeats)
    for solver, row in result.items():
        print(
            f"{solver:10s} {row['median_s']:.3f} s/step  {row['windows_per_s']:.1f} windows/s  "
            f"loss {row['loss']:.6f}  speedup {row['speedup']:.2f}x"
        )


if __name__ == "__main__":  # pragma: no cover
    main()
