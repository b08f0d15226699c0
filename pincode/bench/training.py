"""Training benchmark (docs/benchmarks.md): windows per second of optimisation steps, fp32 and bf16, 1 and 2 processes.

The model is the profile's (``bench`` by default: the CPU yardstick); the data are synthetic
unicycle windows (speed does not depend on values). bf16 is timed only where the CPU has native
bf16 (:func:`pincode.bench.machine.bf16_support`); elsewhere its entries are the reason string.
At the first horizon the same model also trains through plain ``torchcde.cdeint``
(``solver = "torchcde"``, :class:`~pincode.model.solver.TorchcdeRK4`: the same numbers to float
rounding, ``tests/model/test_fixed_rk4.py``), the *before* of the profile's solver: the JSON's
``torchcde_windows_per_s`` and ``speedup_over_torchcde``. At every horizon the trainer as issue 16
found it (:mod:`pincode.bench.training_before`: batches of 16, plain torchcde, the history encoder's
step MLP run on every step) trains the same model on the same threads: the JSON's ``before_after``,
``speedup`` = the profile's fp32 windows/s over it. The batch is the profile's ``[train.cde]
batch_size`` unless given. Each case runs the real loop,
:func:`pincode.train.loop.train_loop`, for one warm-up step and a few timed steps, and divides the
windows of the timed steps by the seconds of their forward/backward/step phases. DDP runs the
same loop under ``torchrun`` with 2 processes (gloo on the CPU), each process its shard of the
global batch, as a child of
:func:`pincode.bench.child.run_child` (rank 0 prints the JSON line it reads back).

By hand (one DDP worker): ``torchrun --nproc_per_node 2 -m pincode.bench.training MODEL_JSON KEEP_MEMORY HORIZON
STEPS BATCH QUICK`` (``MODEL_JSON``: a ``[model]`` as JSON, the layout already chosen; ``KEEP_MEMORY``: 1 or 0).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from functools import partial

import torch

from pincode.bench.child import emit, run_child
from pincode.bench.inference import BENCH_STATS, synthetic_inputs
from pincode.bench.machine import bf16_support
from pincode.bench.progress import BenchProgress
from pincode.bench.training_before import BEFORE_BATCH, BEFORE_SOLVER, use_per_step_history
from pincode.core.config import as_dict, from_mapping
from pincode.model.config import ModelConfig
from pincode.model.history import standing_history
from pincode.model.losses import weights_of
from pincode.model.pincode_model import PINCoDE
from pincode.train.config import LoopSettings
from pincode.train.data import TensorSource
from pincode.train.distributed import init_distributed
from pincode.train.host_memory import keep_freed_memory
from pincode.train.logger import MemoryLogger
from pincode.train.loop import train_loop
from pincode.train.objectives import ForecastObjective
from pincode.train.stage_config import StageConfig


def windows_per_s(
    config: ModelConfig,
    horizon_s: int,
    precision: str,
    steps: int,
    batch: int,
    quick: bool = False,
    solver: str | None = None,
    before: bool = False,
    keep_memory: bool = False,
) -> float:
    """Windows per second over ``steps`` optimisation steps of model ``config`` (this process's group),
    after one untimed warm-up step (:func:`steady_windows_per_s`).

    ``config`` is the profile's ``[model]`` in the layout timed (:func:`bench_model_config`). A history
    model reads a standing past of ``history_s`` seconds (its cost does not depend on the values).
    ``solver`` (``torchcde`` or ``fixed_rk4``) replaces ``config.solver`` when given. ``before``: the
    trainer as issue 16 found it (plain torchcde, the history's step MLP on every step; the caller picks
    :data:`~pincode.bench.training_before.BEFORE_BATCH`). ``keep_memory``: the profile's ``[train]
    keep_freed_memory``, applied as its trainer applies it.
    """
    info = init_distributed()
    if keep_memory:  # as the profile's trainer runs
        keep_freed_memory()
    if before:
        solver = BEFORE_SOLVER
    if solver is not None:
        config = replace(config, solver=solver)
    if quick:
        config = replace(config, ae_hidden=16, field_hidden=16)
    torch.manual_seed(0)
    model = PINCoDE(config, BENCH_STATS)
    model.freeze_autoencoder()
    if before:
        use_per_step_history(model)
    pose0, controls, truth = synthetic_inputs(batch * (steps + 1), config.n_robots, horizon_s)
    history = standing_history(model, pose0).get("history")
    source = TensorSource(truth, controls, batch_size=batch, shuffle=False, history=history)
    settings = LoopSettings(epochs=1, max_steps=steps + 1, precision=precision, eval_every=10**6)
    logger = MemoryLogger()
    train_loop(
        ForecastObjective(model, weights_of(config)), source, settings, dist_info=info, logger=logger, log_every=1
    )
    return steady_windows_per_s(logger, batch) if info.is_main else math.nan  # only rank 0 logs


def steady_windows_per_s(logger: MemoryLogger, batch: int) -> float:
    """Windows/s of the logged steps after the first (which warms the allocator and the thread pool).

    ``logger`` holds the loop's per-step ``windows_per_s`` (``log_every = 1``; rank 0 under DDP, global
    batches of ``batch`` windows): the steps' windows over the sum of their seconds.
    """
    rates = [rate for step, rate in logger.series("windows_per_s") if step > 1]
    if not rates:
        raise ValueError("steady_windows_per_s: no step after the first was logged (steps must be >= 1)")
    return len(rates) * batch / sum(batch / rate for rate in rates)


def bench_model_config(config: ModelConfig, layout: str | None = None) -> ModelConfig:
    """A profile's ``[model]`` ``config`` with ``layout`` (None: its own); ``history_s = 0`` for the joint
    layout (it has no history encoder)."""
    chosen = layout or config.layout
    return replace(config, layout=chosen, history_s=config.history_s if chosen == "per_robot" else 0)


def run_training_bench(
    stage: StageConfig,
    profile: str = "",
    horizons_s: tuple[int, ...] = (60, 240),
    steps: int = 3,
    batch: int | None = None,
    quick: bool = False,
    repeats: int = 1,
    layout: str | None = None,
    progress: BenchProgress | None = None,
) -> dict:
    """The ``training`` object of the benchmark JSON: windows/s per horizon and precision, and DDP with 2 processes.

    ``stage``: the profile's ``[model]`` and ``[train]`` (``pincode bench`` reads the ``bench`` profile);
    ``profile``: its name, recorded in the JSON. ``batch``: windows per step (None: the profile's
    ``[train.cde] batch_size``). ``layout`` replaces the profile's ``model.layout`` (None: the profile's).
    ``progress`` gets a line per run (horizon, precision, repeat, ETA; work estimated as horizon x windows).
    The *before* runs as many windows as the *after* (``steps x batch / 16`` steps of 16).
    """
    if quick:
        horizons_s, steps, batch = (10,), 1, 4
    batch = batch or stage.train.cde.batch_size
    used = bench_model_config(stage.model, layout)
    keep = stage.train.keep_freed_memory
    before_batch = min(BEFORE_BATCH, batch)
    before_steps = max(steps, steps * batch // before_batch)
    progress = progress or BenchProgress("bench training", enabled=False)
    bf16 = bf16_support()
    precisions = ("fp32", "bf16") if bf16.native else ("fp32",)
    first = str(horizons_s[0])
    for horizon in horizons_s:
        for precision in precisions:
            progress.plan(f"{horizon} s {precision}", repeats, work=horizon * (steps + 1) * batch)
    for horizon in horizons_s:
        progress.plan(f"{horizon} s before", repeats, work=horizon * (before_steps + 1) * before_batch)
    progress.plan(f"{first} s solver torchcde", repeats, work=horizons_s[0] * (steps + 1) * batch)
    progress.plan(f"{first} s DDP 2 processes", 1, work=horizons_s[0] * (steps + 1) * batch)
    per_horizon: dict[str, dict[str, float | str]] = {}
    for horizon in horizons_s:
        per_horizon[str(horizon)] = {} if bf16.native else {"bf16": bf16.reason}
        for precision in precisions:
            per_horizon[str(horizon)][precision] = _best_of(
                progress,
                f"{horizon} s {precision}",
                repeats,
                partial(windows_per_s, used, horizon, precision, steps, batch, quick, keep_memory=keep),
            )
    before = {
        str(horizon): _best_of(
            progress,
            f"{horizon} s before",
            repeats,
            partial(
                windows_per_s, used, horizon, "fp32", before_steps, before_batch, quick, before=True, keep_memory=keep
            ),
        )
        for horizon in horizons_s
    }
    plain = _best_of(  # the same model and numerics through plain torchcde.cdeint
        progress,
        f"{first} s solver torchcde",
        repeats,
        partial(windows_per_s, used, horizons_s[0], "fp32", steps, batch, quick, solver="torchcde", keep_memory=keep),
    )
    started = time.perf_counter()
    ddp = ddp_windows_per_s(used, horizons_s[0], steps, batch, quick, keep_memory=keep)
    progress.done(f"{first} s DDP 2 processes", time.perf_counter() - started, note=f"{ddp:.3g} windows/s")
    fp32 = float(per_horizon[first]["fp32"])
    return {
        "profile": profile,
        "layout": used.layout,
        "solver": used.solver,
        "batch": batch,
        "steps": steps,
        "bf16_support": bf16.to_dict(),
        "by_horizon_s": per_horizon,
        "windows_per_s": {"fp32": fp32, "bf16": per_horizon[first]["bf16"], "ddp2": ddp},
        "windows_per_s_horizon_s": horizons_s[0],
        "torchcde_windows_per_s": plain,
        "speedup_over_torchcde": fp32 / plain if plain > 0 else math.nan,
        "before_after": {
            "before": {"batch": before_batch, "solver": BEFORE_SOLVER, "history_pool": "per_step"},
            "after": {"batch": batch, "solver": used.solver, "history_pool": "pooled"},
            "threads": torch.get_num_threads(),
            "by_horizon_s": {
                h: {
                    "before": rate,
                    "after": float(per_horizon[h]["fp32"]),
                    "speedup": _ratio(per_horizon[h]["fp32"], rate),
                }
                for h, rate in before.items()
            },
        },
    }


def _ratio(after: float | str, before: float) -> float:
    return float(after) / before if before > 0 else math.nan


def _best_of(progress: BenchProgress, label: str, repeats: int, run: Callable[[], float]) -> float:
    """The largest of ``repeats`` runs of ``run`` (windows/s), each reported to ``progress`` under ``label``."""
    rates = []
    for repeat in range(1, repeats + 1):
        started = time.perf_counter()
        rates.append(run())
        progress.done(label, time.perf_counter() - started, repeat, repeats, note=f"{rates[-1]:.3g} windows/s")
    return max(rates)


def ddp_windows_per_s(
    config: ModelConfig, horizon_s: int, steps: int, batch: int, quick: bool = False, keep_memory: bool = False
) -> float:
    """Windows/s of :func:`windows_per_s` (fp32) under ``torchrun --nproc_per_node 2`` (1 thread per process)."""
    args = [
        "--standalone",
        "--nproc_per_node",
        "2",
        "-m",
        "pincode.bench.training",
        json.dumps(as_dict(config)),
        "1" if keep_memory else "0",
        str(horizon_s),
        str(steps),
        str(batch),
        "1" if quick else "0",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return float(run_child("torch.distributed.run", args, "DDP benchmark", 1800, env=env)["windows_per_s"])


def _main(argv: list[str]) -> None:
    """One DDP worker: ``MODEL_JSON KEEP_MEMORY HORIZON STEPS BATCH QUICK`` (:func:`ddp_windows_per_s` writes them)."""
    config = from_mapping(ModelConfig, json.loads(argv[0]), "pincode.bench.training MODEL_JSON [model]")
    keep, horizon, steps, batch, quick = argv[1] == "1", int(argv[2]), int(argv[3]), int(argv[4]), argv[5] == "1"
    rate = windows_per_s(config, horizon, "fp32", steps, batch, quick, keep_memory=keep)
    if int(os.environ.get("RANK", "0")) == 0:
        emit({"windows_per_s": rate})


if __name__ == "__main__":
    _main(sys.argv[1:])
