"""Cache keys and retry rules for the flows.

A task's cache key is a SHA-256 (Prefect uses it as a file name, so it must be path-safe) of
its task name, the fingerprints of its inputs (source files, lake snapshot, dataset id, upstream
artifact), its config and the version of the code it runs. A changed input therefore recomputes
exactly the tasks that depend on it; a rerun after a crash reuses every completed task.

Cached tasks return a small ``dict`` whose ``"outputs"`` list names the files or folders they
produced. A stored result is reused only while every one of those still exists: otherwise the
key gets a fresh nonce and the task runs again (Prefect would otherwise hand back a path to
something deleted since).

Stored results are JSON and nothing else. Prefect decodes a stored record with the serializer
*named in the record*, so a pickle record planted under ``.state/prefect-results`` would be
unpickled on a cache hit even though every task here writes JSON. The cache policy
:class:`OutputChecked` (a subclass of Prefect's public ``CachePolicy``) therefore reads the
record's raw bytes first (:func:`untrusted_reason`): unless it is plain JSON written by Prefect's
default JSON serializer, with no object or exception markers outside a few value types, the key
gets a nonce, the task recomputes and the planted file is never decoded. What this cannot close:
on a trusted key Prefect's own lookup reads the file once more, so a record swapped in between
the check and that read (milliseconds) would be decoded; the result folder must be writable by
the worker's user only (docs/operations.md).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import hashlib
import inspect
import json
import uuid
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from prefect.cache_policies import CachePolicy

from pincode.core.errors import PincodeError
from pincode.lake.layout import DAY_GLOB, day_name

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
    return sorted(p for p in root.glob(f"{DAY_GLOB}/*.parquet") if not p.name.startswith("."))


def lake_snapshot(lake: Path | str, table: str, days: Iterable[str] | None = None) -> str:
    """Fingerprint of a lake table's published partitions (only ``days``' partitions if given)."""
    files = partition_files(lake, table)
    if days is not None:
        wanted = {day_name(dt.date.fromisoformat(d)) for d in days}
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


#: the only ``__class__`` markers a trusted record may hold (Prefect's JSON encoder writes them for these)
SAFE_JSON_CLASSES = frozenset(
    {
        "pathlib.PosixPath",
        "pathlib.Path",
        "pathlib.PurePosixPath",
        "datetime.datetime",
        "datetime.date",
        "datetime.timedelta",
        "uuid.UUID",
    }
)


@lru_cache(maxsize=1)
def _trusted_serializer() -> dict[str, Any]:
    from prefect.serializers import JSONSerializer

    return JSONSerializer().model_dump(mode="json")


def _marker_problem(value: Any) -> str | None:
    """Why decoded JSON ``value`` holds something Prefect's decoder would import or build; None if nothing."""
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            if "__exc_type__" in item:
                return f"an exception marker {item['__exc_type__']!r}"
            if "__class__" in item and item["__class__"] not in SAFE_JSON_CLASSES:
                return f"an object marker {item['__class__']!r}"
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
    return None


def untrusted_reason(content: bytes) -> str | None:
    """Why the stored result record ``content`` must not be decoded; None if it is plain JSON data.

    Trusted means: the record parses as JSON; its serializer (``metadata.serializer``, or the legacy
    top-level ``serializer``) equals Prefect's default ``JSONSerializer`` field for field (so no
    ``pickle``, no custom ``jsonlib`` or ``object_decoder`` to import); its payload parses as JSON
    and holds no markers outside :data:`SAFE_JSON_CLASSES`.
    """
    try:
        record = json.loads(content)
    except (ValueError, UnicodeDecodeError):
        return "the record is not JSON (a pickle or other binary payload)"
    if not isinstance(record, dict):
        return "the record is not a JSON object"
    legacy = "data" in record and "serializer" in record
    serializer = record.get("serializer") if legacy else (record.get("metadata") or {}).get("serializer")
    if serializer != _trusted_serializer():
        kind = serializer.get("type") if isinstance(serializer, dict) else serializer
        return f"its serializer is {kind!r} with settings other than Prefect's plain JSON serializer"
    payload = record.get("data") if legacy else record.get("result")
    if not isinstance(payload, str):
        return "its payload is not JSON text"
    try:
        problem = _marker_problem(json.loads(payload))
    except ValueError:
        return "its payload is not JSON"
    return f"its payload holds {problem}" if problem else None


def _stored_record(store: Any, key: str) -> bytes | None:
    """Raw bytes of the record under ``key`` in ``store`` (a Prefect ``ResultStore``); None if none.

    Read through the storage block's public ``read_path`` (``LocalFileSystem`` and the other
    ``WritableFileSystem`` blocks), never ``store.exists`` or ``store.read``: both decode the record.
    """
    if store.metadata_storage is not None:
        raise PincodeError("results with separate metadata storage are not supported by the trusted cache")
    storage = store.result_storage
    if storage is None:
        from prefect.results import get_default_result_storage

        storage = get_default_result_storage()
    try:
        content = storage.read_path(key)
    except (ValueError, OSError):  # LocalFileSystem: ValueError "Path ... does not exist"
        return None
    if inspect.isawaitable(content):  # an async task: this policy reads synchronously only
        getattr(content, "close", lambda: None)()
        raise PincodeError("OutputChecked is a cache policy for sync tasks (the record was read asynchronously)")
    return content or None


def _trusted_value(content: bytes) -> Any:
    """The result held by trusted record ``content`` (:func:`untrusted_reason` is None), decoded by
    Prefect's plain JSON serializer (only the markers of :data:`SAFE_JSON_CLASSES` remain to decode)."""
    from prefect.serializers import JSONSerializer

    record = json.loads(content)
    legacy = "data" in record and "serializer" in record
    payload = record["data"] if legacy else record["result"]
    return JSONSerializer().loads(payload.encode())


@dataclasses.dataclass(kw_only=True)
class OutputChecked(CachePolicy):
    """A Prefect cache policy (``@task(cache_policy=OutputChecked(parts=..., code=(...)))``): the key is
    ``digest(task name, parts(inputs), code_version(*code))``.

    If a record is stored under that key but is not trusted JSON (:func:`untrusted_reason`), or one
    of its ``"outputs"`` is gone, or it cannot be read, :meth:`compute_key` returns a fresh key
    instead, so the task recomputes and the record is never decoded by Prefect. Only Prefect's
    public API is used: ``CachePolicy.compute_key``, the task context's ``result_store`` and its
    storage block's ``read_path``.
    """

    parts: Callable[[dict[str, Any]], Any]
    """What of the task's inputs the key holds: fingerprints, resolved paths, configs (JSON-able,
    dataclasses allowed); called with the task's parameters by name."""

    code: tuple[str, ...] = ()
    """Folders or files under the repo whose source is hashed into the key (:func:`code_version`)."""

    def key(self, task_name: str, inputs: dict[str, Any]) -> str:
        """The key of ``inputs`` before any check of what is stored under it."""
        return digest(task_name, self.parts(inputs), code_version(*self.code) if self.code else "")

    def compute_key(
        self,
        task_ctx: Any,
        inputs: dict[str, Any],
        flow_parameters: dict[str, Any],
        **kwargs: Any,
    ) -> str | None:
        name = task_ctx.task.name
        key = self.key(name, inputs)
        store = getattr(task_ctx, "result_store", None)
        if store is None:
            return key
        try:
            content = _stored_record(store, key)
            if content is None:
                return key
            reason = untrusted_reason(content)
            if reason is not None:
                _warn(f"stored result {key[:12]}... of task {name!r} ignored: {reason}")
                return digest(key, "untrusted", uuid.uuid4().hex)
            if not _outputs_exist(_trusted_value(content)):
                return digest(key, "outputs-missing", uuid.uuid4().hex)
        except Exception as exc:  # an unreadable record is a cache miss, never a failure
            _warn(f"stored result {key[:12]}... of task {name!r} unreadable ({type(exc).__name__}): recomputing")
            return digest(key, "unreadable", uuid.uuid4().hex)
        return key


def _warn(message: str) -> None:
    import logging

    logging.getLogger("pincode.flows.caching").warning(message)


def untrusted_records(folder: Path | str) -> dict[Path, str]:
    """Every file under a local result store ``folder`` that is not trusted JSON, with the reason
    (the security scan of ``.state/prefect-results``; lock files are skipped)."""
    out = {}
    for path in sorted(Path(folder).rglob("*")):
        if path.is_file() and path.suffix != ".lock":
            reason = untrusted_reason(path.read_bytes())
            if reason is not None:
                out[path] = reason
    return out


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
    """Prefect ``retry_condition_fn``: retry only when the failure was transient.

    A task that ran past its own ``timeout_seconds`` (``[timeouts]``) is not retried: a hung stage would
    most likely hang again, and its retries would hold the deployment's one slot as long again."""
    from prefect.task_engine import TaskRunTimeoutError

    try:
        state.result()
    except BaseException as exc:  # noqa: BLE001 - we classify whatever the task raised
        return not isinstance(exc, TaskRunTimeoutError) and is_transient(exc)
    return False
