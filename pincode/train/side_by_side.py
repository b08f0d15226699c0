"""Independent trainings (learned baselines, ablations) run side by side, one process each.

At the widths of the demo and bench models the trainer is dispatch-bound: a second thread buys a
process little, a second process nearly doubles the throughput (docs/training.md, the bench run:
two one-thread processes trained at 68 windows/s each against 59-63 for one two-thread process on
the 2-core AMD EPYC). So a profile's ``[train] threads`` says how many threads one training uses,
and :func:`trainings_at_once` fills the usable cores with trainings of that many threads: the bench
profile (``threads = 1``) trains two at a time on 2 cores, the demo profile (``threads = 2``) one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from pincode.config import require
from pincode.cpu import usable_cores
from pincode.workers import in_order

T = TypeVar("T")


def trainings_at_once(threads: int, trainings: int, requested: int = 0, cores: int | None = None) -> int:
    """How many of ``trainings`` independent trainings to run at once.

    Args:
        threads: torch threads one training uses (``[train] threads``).
        trainings: how many are to be trained.
        requested: the user's choice (``--train-workers``); 0 chooses: the usable ``cores`` (default:
            this process's) divided by ``threads``.
    Returns:
        A count in ``[1, max(trainings, 1)]``.
    """
    require(requested >= 0, f"train workers must be >= 0 (0: as many as the cores allow), got {requested}")
    chosen = requested or (cores if cores is not None else usable_cores()) // max(threads, 1)
    return max(1, min(chosen, trainings))


def threads_each(workers: int, threads: int, cores: int | None = None) -> int:
    """Threads per training when ``workers`` run at once: ``threads``, cut so that the trainings share the cores
    instead of oversubscribing them (two 2-thread trainings on 2 cores run at 1 thread each)."""
    if workers <= 1:
        return threads
    return max(1, min(threads, (cores if cores is not None else usable_cores()) // workers))


def side_by_side(function: Callable[..., T], jobs: list[tuple[Any, ...]], workers: int, **options: Any) -> Iterator[T]:
    """``function(*job, **options)`` for each job, in order; ``workers > 1`` runs them in that many spawned
    processes (:func:`pincode.workers.in_order`: ``function`` must be a module-level function and the jobs
    picklable), 1 in this process, one after the other."""
    if workers <= 1:
        for job in jobs:
            yield function(*job, **options)
        return
    yield from in_order(function, jobs, workers, **options)
