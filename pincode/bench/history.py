"""One JSON history of ``pincode bench`` runs: a record per run, appended atomically, read back with clear errors.

The history is a JSON Lines file (one record, one JSON object, per line; default
:data:`DEFAULT_HISTORY` in the repository, ``PINCODE_BENCH_HISTORY`` or ``--history FILE`` elsewhere).
A record (:func:`make_record`) holds:

- ``kind``: ``"inference"``, ``"pipeline"``, ``"training"`` or ``"forecast"`` (``pincode bench all``
  appends one record per kind it ran);
- ``date`` (UTC, ISO 8601), ``command`` (the command line), ``options`` (the options as parsed);
- ``commit`` (``git rev-parse HEAD`` of the source tree, None outside one) and ``dirty`` (uncommitted
  changes to tracked files);
- ``machine``: :func:`pincode.bench.machine.machine_info` (CPU model and flags, ``cpu_kind``, torch
  version, threads, ATen's capability and any AVX2 emulation) and ``load_before`` / ``load_after``
  (the 1, 5 and 15 minute load averages);
- ``result``: the bench's own JSON object for that kind, whole;
- ``source``: ``"bench"``, or ``"imported from docs/benchmarks.md"`` for the figures of runs made before
  the history existed (seeded once with their date and CPU, ``result`` holding what the doc printed).

:func:`append_record` rewrites the file through :func:`pincode.core.atomic.write_text_atomic` under an
exclusive lock on its folder, so a reader never sees half a line and two benches finishing at once both land.
:func:`read_history` names the file and line of anything that is not a record.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import json
import os
import shlex
import subprocess
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from pincode.core.atomic import write_text_atomic
from pincode.core.errors import DataError

REPO_ROOT = Path(__file__).resolve().parents[2]
"""The source tree this package was imported from (holds ``docs/`` in a checkout)."""
DEFAULT_HISTORY = REPO_ROOT / "docs" / "benchmarks" / "history.jsonl"
"""Where runs are recorded by default: in the repository, beside the page generated from it."""
HISTORY_ENV = "PINCODE_BENCH_HISTORY"
"""Environment variable that replaces :data:`DEFAULT_HISTORY` (``--history`` replaces both)."""
SCHEMA = 1
"""Version of the record layout."""
KINDS = ("inference", "pipeline", "training", "forecast")
"""The kinds of record (one per bench that ran)."""
REQUIRED = ("schema", "kind", "date", "machine", "result", "source")
"""Keys every record has."""


def history_path(given: Path | str | None = None) -> Path | None:
    """The history file: ``given``, else ``$PINCODE_BENCH_HISTORY``, else :data:`DEFAULT_HISTORY` when the
    package runs from a source tree with a ``docs/`` folder; None where there is none of these."""
    if given is not None:
        return Path(given)
    if os.environ.get(HISTORY_ENV):
        return Path(os.environ[HISTORY_ENV])
    return DEFAULT_HISTORY if (REPO_ROOT / "docs").is_dir() else None


def git_commit(root: Path = REPO_ROOT) -> tuple[str | None, bool | None]:
    """``(commit, dirty)`` of the source tree at ``root``; ``(None, None)`` outside a git checkout."""
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=30,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None, None
    return head or None, bool(status.strip())


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages, None where the OS has none."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def make_record(
    kind: str,
    result: Mapping,
    machine: Mapping,
    options: Mapping | None = None,
    command: str | None = None,
    load_before: list[float] | None = None,
    date: str | None = None,
    source: str = "bench",
    commit: tuple[str | None, bool | None] | None = None,
) -> dict:
    """A history record of one run of ``kind`` (see the module doc); date and load filled in here, and the
    commit (``(commit, dirty)`` as :func:`git_commit` gives it when the run started; default: now)."""
    if kind not in KINDS:
        raise ValueError(f"history record: kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if commit is None:
        commit = git_commit() if source == "bench" else (None, None)
    head, dirty = commit
    return {
        "schema": SCHEMA,
        "kind": kind,
        "date": date or dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "command": command if command is not None else shlex.join(["pincode", *sys.argv[1:]]),
        "options": dict(options or {}),
        "commit": head,
        "dirty": dirty,
        "machine": dict(machine),
        "load_before": load_before,
        "load_after": load_average() if source == "bench" else None,
        "result": dict(result),
        "source": source,
    }


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive lock on ``path``'s folder for the duration (other appenders wait; no lock file is left)."""
    handle = os.open(path.parent, os.O_RDONLY)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield
    finally:
        fcntl.flock(handle, fcntl.LOCK_UN)
        os.close(handle)


def append_record(path: Path | str, record: Mapping) -> None:
    """Append ``record`` as one line to the history at ``path`` (made, with its folder, if missing).

    The file is rewritten whole under a temporary name and renamed into place (atomic), under an
    exclusive lock; the existing lines are kept byte for byte.

    Raises:
        DataError: ``record`` lacks a key of :data:`REQUIRED` (nothing is written).
    """
    missing = [key for key in REQUIRED if key not in record]
    if missing:
        raise DataError(f"{path}: a history record needs {', '.join(missing)}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    line = json.dumps(record, default=str, sort_keys=False)
    with _locked(path):
        before = path.read_text() if path.exists() else ""
        if before and not before.endswith("\n"):
            before += "\n"
        write_text_atomic(path, before + line + "\n")


def read_history(path: Path | str) -> list[dict]:
    """Every record of the history at ``path``, in file order (blank lines skipped).

    Raises:
        DataError: the file is missing, or a line is not JSON or not a record
            (``"FILE line N: ..."``, naming what is wrong).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no benchmark history there")
    records = []
    for number, text in enumerate(path.read_text().splitlines(), start=1):
        if not text.strip():
            continue
        try:
            record = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DataError(f"{path} line {number}: not JSON ({exc.msg} at column {exc.colno})") from None
        if not isinstance(record, dict):
            raise DataError(f"{path} line {number}: a record is a JSON object, got {type(record).__name__}")
        missing = [key for key in REQUIRED if key not in record]
        if missing:
            raise DataError(f"{path} line {number}: a record needs {', '.join(missing)}")
        if record["kind"] not in KINDS:
            raise DataError(f"{path} line {number}: kind must be one of {', '.join(KINDS)}, got {record['kind']!r}")
        records.append(record)
    return records
