"""Forecast latency of a floor and throughput against batch size, end to end through :class:`Forecaster`.

``pincode bench forecast --model DIR [--model DIR ...] [--robots 100] [--horizon 60]
[--batches 1,2,4,...] [--repeats 5] [--threads 2] [--json FILE]`` (DIR: a model folder or a
training output; ``--paper`` adds the paper-size joint and per_robot models, untrained). Each
figure is the median of ``repeats`` timed calls of ``Forecaster.forecast`` on ``B`` floors of
``robots`` robots (synthetic poses on a 100 x 60 m floor, random controls); a joint model's time
includes the balanced spatial grouping of every floor. Throughput is robot-seconds forecast per
second of wall time.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import torch

from pincode.forecast.service import Forecaster
from pincode.model.history import standing_history


def _inputs(batch: int, robots: int, horizon_s: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    pose0 = torch.rand(batch, robots, 3, generator=g) * torch.tensor([100.0, 60.0, 6.28]) - torch.tensor([0, 0, 3.14])
    controls = torch.rand(batch, robots, horizon_s + 1, 2, generator=g) * torch.tensor([1.2, 0.6]) - torch.tensor(
        [0, 0.3]
    )
    return pose0, controls


def time_floors(forecaster: Forecaster, batch: int, robots: int, horizon_s: int, repeats: int) -> float:
    """Median seconds of one ``forecast`` call on ``batch`` floors of ``robots`` robots over ``horizon_s``."""
    pose0, controls = _inputs(batch, robots, horizon_s)
    history = standing_history(forecaster, pose0).get("history")  # a history model's stand-in past
    forecaster.forecast(pose0, controls, 1.0, history)  # warm-up
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        forecaster.forecast(pose0, controls, 1.0, history)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def measure(forecaster: Forecaster, robots: int, horizon_s: int, batches: list[int], repeats: int) -> dict[str, Any]:
    """``{"latency_s": batch-1 seconds, "by_batch": {B: {"seconds", "robot_s_per_s"}}, "peak_batch": B}``."""
    by_batch = {}
    for b in batches:
        seconds = time_floors(forecaster, b, robots, horizon_s, repeats if b <= 8 else max(2, repeats // 2))
        by_batch[b] = {"seconds": seconds, "robot_s_per_s": b * robots * horizon_s / seconds}
    peak = max(by_batch, key=lambda b: by_batch[b]["robot_s_per_s"])
    return {
        "latency_s": by_batch[batches[0]]["seconds"] if batches[0] == 1 else None,
        "by_batch": by_batch,
        "peak_batch": peak,
    }


def paper_models() -> dict[str, Forecaster]:
    """The paper-size joint and per_robot models, untrained: ``{"paper_joint", "paper_per_robot"}``."""
    from pincode.bench.inference import BENCH_STATS, PAPER_MODEL
    from pincode.model.pincode_model import PINCoDE

    out = {}
    for layout in ("joint", "per_robot"):
        config = dataclasses.replace(PAPER_MODEL, layout=layout)
        if layout == "per_robot":
            config = dataclasses.replace(config, latent_per_robot=3)
        out[f"paper_{layout}"] = Forecaster(PINCoDE(config, BENCH_STATS).eval(), source=f"paper-size {layout}")
    return out


def run_forecast_bench(
    forecasters: dict[str, Forecaster],
    robots: int,
    horizon_s: int,
    batches: list[int],
    repeats: int,
    threads: int,
    echo: Callable[[str], None] = print,
) -> dict[str, Any]:
    """:func:`measure` every forecaster; ``echo`` gets a line per model (its batch curve and peak).

    Returns:
        ``{"robots", "horizon_s", "threads", "load_average", "models": {name: measure(...)},
        "load_average_after"}`` (load averages: ``os.getloadavg()`` before and after).
    """
    doc: dict[str, Any] = {
        "robots": robots,
        "horizon_s": horizon_s,
        "threads": threads,
        "load_average": os.getloadavg(),
        "models": {},
    }
    for name, f in forecasters.items():
        res = measure(f, robots, horizon_s, batches, repeats)
        doc["models"][name] = res
        curve = ", ".join(
            f"B={b}: {r['seconds']:.3f} s ({r['robot_s_per_s']:.0f} robot-s/s)" for b, r in res["by_batch"].items()
        )
        echo(f"{name}: {robots} robots x {horizon_s} s; {curve}; peak at B={res['peak_batch']}")
    doc["load_average_after"] = os.getloadavg()
    return doc
