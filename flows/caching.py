"""Cache keys and retry rules for the flows.

A task's cache key is a SHA-256 (Prefect uses it as a file name, so it must be path-safe) of
its task name, the fingerprints of its inputs (source files, lake snapshot, dataset id, upstream
artifact), its config and the version of the code it runs. A changed input therefore recomputes
exactly the tasks that depend on it; a rerun after a crash reuses every completed task.

Cached tasks return a small ``dict`` whose ``"outputs"`` list names the files or folders they
produced. A stored result is reused only while every one of those still exists: otherwise the
key gets a fresh nonce and the task runs again (Prefect would otherwise hand back a path to
something deleted since).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import uuid
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from pincode.errors import PincodeError

REPO = Path(__file__).resolve().parent.parent


def digest(*parts: Any) -> str:
    """SHA-256 hex of ``parts`` as canonical JSON (dataclasses and paths allowed)."""

    def default(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return dataclasses.asdict(value)
        return str(value)

    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=default).encode()).hexdigest()


@lru_cache(maxsize=None)
def code_version(*packages: str) -> str:
    """Hash of the source files of ``packages`` (folders under the repo, e.g. ``pincode/lake``, ``sql``).

    Uncommitted edits count, so a code change recomputes the tasks that run that code.
    """
    h = hashlib.sha256()
    for package in sorted(packages):
        root = REPO / package
        files = sorted(root.rglob("*")) if root.is_dir() else [root]
        for f in files:
            if f.is_file() and f.suffix in (".py", ".sql", ".toml", ".json") and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(REPO)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()


def files_fingerprint(paths: Iterable[Path]) -> str:
    """Hash of (relative name, size, mtime) of files: cheap change detection for sources and partitions."""
    rows = []
    for p in sorted(paths):
        st = p.stat()
        rows.append((str(p), st.st_size, st.st_mtime_ns))
    return digest(rows)


def partition_files(lake: Path | str, table: str) -> list[Path]:
    """Published Parquet files of one lake table (``poses``, ``poses_1hz``); hidden staging names skipped."""
    root = Path(lake) / table
    return sorted(p for p in root.glob("date=*/*.parquet") if not p.name.startswith("."))


def lake_snapshot(lake: Path | str, table: str, days: Iterable[str] | None = None) -> str:
    """Fingerprint of a lake table's published partitions (only ``days``' partitions if given)."""
    files = partition_files(lake, table)
    if days is not None:
        wanted = {f"date={d}" for d in days}
        files = [f for f in files if f.parent.name in wanted]
    return files_fingerprint(files)


def content_hash(lake: Path | str, tables: Iterable[str] = ("poses", "poses_1hz")) -> str:
    """Hash of the *bytes* of every published partition (compares lakes written by different runners)."""
    h = hashlib.sha256()
    for table in tables:
        for f in partition_files(lake, table):
            h.update(str(f.relative_to(Path(lake))).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def _outputs_exist(value: Any) -> bool:
    if not isinstance(value, Mapping):
        return True
    return all(Path(p).exists() for p in value.get("outputs", ()))


def output_checked_key(parts: Callable[[dict[str, Any]], Any], *code: str) -> Callable[[Any, dict[str, Any]], str]:
    """A Prefect ``cache_key_fn``: ``digest(task name, parts(params), code_version(*code))``.

    If a result is stored under that key but one of its ``"outputs"`` is gone (or the record
    cannot be read), returns a fresh key instead, so the task recomputes.
    """

    def key_fn(ctx: Any, params: dict[str, Any]) -> str:
        key = digest(ctx.task.name, parts(params), code_version(*code) if code else "")
        store = getattr(ctx, "result_store", None)
        try:
            if store is not None and store.exists(key) and not _outputs_exist(store.read(key).result):
                return digest(key, "outputs-missing", uuid.uuid4().hex)
        except Exception:  # an unreadable record is a cache miss, never a failure
            return digest(key, "unreadable", uuid.uuid4().hex)
        return key

    return key_fn


#: exception types worth retrying: the network, the tracking server, a busy file system
TRANSIENT_ERRORS: tuple[type[BaseException], ...] = (ConnectionError, TimeoutError, OSError)


def is_transient(exc: BaseException | None) -> bool:
    """True for network/file-system hiccups and MLflow server errors; never for data or config errors."""
    if exc is None or isinstance(exc, PincodeError):
        return False
    if isinstance(exc, (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError)):
        return False
    if isinstance(exc, TRANSIENT_ERRORS):
        return True
    try:
        from mlflow.exceptions import MlflowException, RestException

        if isinstance(exc, RestException):
            return getattr(exc, "get_http_status_code", lambda: 500)() >= 500
        if isinstance(exc, MlflowException):
            return "TEMPORARILY_UNAVAILABLE" in str(getattr(exc, "error_code", ""))
    except ImportError:  # pragma: no cover
        pass
    return False


def retry_transient(task: Any, task_run: Any, state: Any) -> bool:
    """Prefect ``retry_condition_fn``: retry only when the failure was transient."""
    try:
        state.result()
    except BaseException as exc:  # noqa: BLE001 - we classify whatever the task raised
        return is_transient(exc)
    return False
