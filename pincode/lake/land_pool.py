"""Landing new files in worker processes (``IngestConfig.workers > 1``).

Landing a file (:func:`pincode.lake.land.land_file`: chunked read, typing, row rules, one
fragment per day) reads only that file and writes only its own staging folder, so files are
independent until the commit. :func:`land_files` runs ``land_file`` for several files at once in
``spawn``ed worker processes and hands the results back **in the plan's order**; the ingesting
process logs each one, counts it in the progress and, once every file is back, gates and commits
them as the serial run does (:func:`pincode.lake.ingest.ingest`).

A fragment's bytes depend only on its file, the config, the run id and the run's clock (all passed
to the worker), never on which process wrote it, so the committed lake is the serial run's.
Nothing a worker writes is visible before the commit: a crash or an error leaves staging only,
which the run's cleanup (or the next run's recovery) removes.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Generator
from pathlib import Path

from pincode.core.workers import in_order
from pincode.lake.config import IngestConfig
from pincode.lake.land import Landed, land_file
from pincode.lake.sources import SourceFile


def land_files(
    jobs: list[tuple[SourceFile, str]],
    config: IngestConfig,
    run_id: str,
    staging: Path,
    run_range: tuple[dt.datetime | None, dt.datetime | None],
    now: dt.datetime,
    workers: int,
) -> Generator[Landed, None, None]:
    """``land_file(src, sha, config, run_id, staging / sha, run_range, now)`` for each ``(src, sha)`` of
    ``jobs``, ``workers`` files at a time in worker processes; yields the results in the order of ``jobs``.

    A file's error is raised when its turn comes (the files before it are yielded first). Closing
    the generator, or an error, cancels the files not started and waits for the running ones, so
    nothing writes into staging once it returns (the caller may then remove it).
    """
    return in_order(
        land_file, [(src, sha, config, run_id, staging / sha, run_range, now) for src, sha in jobs], workers
    )
