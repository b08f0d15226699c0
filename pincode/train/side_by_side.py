"""Independent trainings (learned baselines, ablations) run side by side, one process each.

At the widths of the demo and bench models the trainer is dispatch-bound: a second thread buys a
training little, a second process nearly doubles the throughput. Measured on the quiet 2-core AMD
EPYC (docs/training.md): one training of 2 threads 69.7 windows/s, of 1 thread 52.8, DDP on 2
processes 78.8; two one-thread trainings side by side 68 each, 136 together. So independent
trainings fill the usable cores with processes (:func:`trainings_at_once`), each with the cores
left to it (:func:`threads_each`, at most the profile's ``[train] threads``, which is what a
training alone uses): on 2 cores two at a time, one thread each.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from pincode.core.config import require
from pincode.core.cpu import usable_cores
from pincode.core.workers import in_order

T = TypeVar("T")


def trainings_at_once(trainings: int, requested: int = 0, cores: int | None = None) -> int:
    """How many of ``trainings`` independent trainings to run at once: ``requested`` (``--train-workers``), or
    (0) one per usable core (``cores``, default: this process's); a count in ``[1, max(trainings, 1)]``."""
    require(requested >= 0, f"train workers must be >= 0 (0: one per usable core), got {requested}")
    chosen = requested or (cores if cores is not None else usable_cores())
    return max(1, min(chosen, trainings))


def threads_each(workers: int, threads: int, cores: int | None = None) -> int:
    """Threads per training when ``workers`` run at once: ``threads``, cut so that the trainings share the cores
    instead of oversubscribing them (two 2-thread trainings on 2 cores run at 1 thread each)."""
    if workers <= 1:
        return threads
    return max(1, min(threads, (cores if cores is not None else usable_cores()) // workers))


def side_by_side(function: Callable[..., T], jobs: list[tuple[Any, ...]], workers: int, **options: Any) -> Iterator[T]:
    """``function(*job, **options)`` for each job, in order; ``workers > 1`` runs them in that many spawned
    processes (:func:`pincode.core.workers.in_order`: ``function`` must be a module-level function and the jobs
    picklable), 1 in this process, one after the other."""
    if workers <= 1:
        for job in jobs:
            yield function(*job, **options)
        return
    yield from in_order(function, jobs, workers, **options)
