"""Repeat-and-take-the-median timing for benchmarks (never used in unit tests as a pass criterion).

:func:`timed_runs` times several functions in turns, the order reversed every other round
(``a, b, c, c, b, a, a, b, c, ...``): on a shared machine the load drifts over minutes, and
alternating spreads the drift over every function alike (a steady drift cancels over each pair of
rounds), so their ratio is fairer than that of back-to-back blocks. With a single repeat the
first function still runs first: on a loaded machine one round is not enough for a ratio.
Beside wall seconds it keeps the process's CPU seconds (user + system, every thread), which on a
shared machine depend far less on the wait for a core (they still count OpenMP's spin-waits).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Mapping

OnRun = Callable[[str, int, int, float], None]
"""``on_run(name, repeat, repeats, seconds)``, called after every timed run (1-based ``repeat``)."""


def summary(times: list[float], cpu: list[float] | None = None) -> dict[str, float]:
    """``{"min_s", "median_s", "max_s"}`` of wall seconds, and ``"cpu_median_s"`` of CPU seconds when given."""
    out = {"min_s": min(times), "median_s": statistics.median(times), "max_s": max(times)}
    if cpu:
        out["cpu_median_s"] = statistics.median(cpu)
    return out


def median_seconds(fn: Callable[[], object], repeats: int = 3, warmup: int = 1) -> dict[str, float]:
    """Run ``fn`` ``warmup`` times untimed, then ``repeats`` times; min/median/max wall seconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return summary(times)


def timed_runs(
    fns: Mapping[str, Callable[[], object]], repeats: int = 3, on_run: OnRun | None = None
) -> dict[str, dict[str, float]]:
    """Time every function of ``fns`` ``repeats`` times, in turns (reversed every other round); no warm-up.

    Returns:
        ``{name: {"min_s", "median_s", "max_s", "cpu_median_s"}}`` in the order of ``fns``.
    """
    times: dict[str, list[float]] = {name: [] for name in fns}
    cpu: dict[str, list[float]] = {name: [] for name in fns}
    repeats = max(1, repeats)
    order = list(fns)
    for repeat in range(1, repeats + 1):
        for name in order if repeat % 2 else reversed(order):
            fn = fns[name]
            start, start_cpu = time.perf_counter(), time.process_time()
            fn()
            seconds = time.perf_counter() - start
            times[name].append(seconds)
            cpu[name].append(time.process_time() - start_cpu)
            if on_run is not None:
                on_run(name, repeat, repeats, seconds)
    return {name: summary(values, cpu[name]) for name, values in times.items()}
