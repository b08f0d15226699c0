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
unpickled on a cache hit even though every task here writes JSON. :func:`output_checked_key`
therefore reads the record's raw bytes first (:func:`untrusted_reason`): unless it is plain JSON
written by Prefect's default JSON serializer, with no object or exception markers outside a few
value types, the key gets a nonce, the task recomputes and the planted file is never decoded.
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

    Never ``store.exists``: Prefect's ``exists`` decodes the whole record to read its expiry.
    """
    from prefect._internal.compatibility.blocks import call_explicitly_sync_block_method
    from prefect.results import get_default_result_storage

    if store.metadata_storage is not None:
        raise PincodeError("results with separate metadata storage are not supported by the trusted cache")
    if store.result_storage is None:
        store.result_storage = get_default_result_storage(_sync=True)  # type: ignore[call-arg]  # async_dispatch takes _sync
    try:
        content = call_explicitly_sync_block_method(store.result_storage, "read_path", (key,), {})
    except (ValueError, OSError):  # LocalFileSystem: ValueError "Path ... does not exist"
        return None
    return content or None


def _trusted_record(store: Any, key: str, content: bytes) -> Any:
    """Decode checked ``content`` once and hand the record to the store's memory cache, so Prefect's
    lookup uses these bytes, not whatever the file holds a moment later."""
    from prefect._internal.result_records import ResultRecord

    record: Any = ResultRecord.deserialize(content)
    cache = getattr(store, "cache", None)
    if isinstance(cache, dict) and getattr(store, "cache_result_in_memory", False):
        cache[store._resolved_key_path(key)] = record
    return record


def output_checked_key(parts: Callable[[dict[str, Any]], Any], *code: str) -> Callable[[Any, dict[str, Any]], str]:
    """A Prefect ``cache_key_fn``: ``digest(task name, parts(params), code_version(*code))``.

    If a record is stored under that key but is not trusted JSON (:func:`untrusted_reason`), or
    one of its ``"outputs"`` is gone, or it cannot be read, returns a fresh key instead, so the task
    recomputes and the record is never decoded.
    """

    def key_fn(ctx: Any, params: dict[str, Any]) -> str:
        key = digest(ctx.task.name, parts(params), code_version(*code) if code else "")
        store = getattr(ctx, "result_store", None)
        if store is None:
            return key
        try:
            content = _stored_record(store, key)
            if content is None:
                return key
            reason = untrusted_reason(content)
            if reason is not None:
                _warn(f"stored result {key[:12]}... of task {ctx.task.name!r} ignored: {reason}")
                return digest(key, "untrusted", uuid.uuid4().hex)
            if not _outputs_exist(_trusted_record(store, key, content).result):
                return digest(key, "outputs-missing", uuid.uuid4().hex)
        except Exception:  # an unreadable record is a cache miss, never a failure
            return digest(key, "unreadable", uuid.uuid4().hex)
        return key

    return key_fn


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
    """Prefect ``retry_condition_fn``: retry only when the failure was transient."""
    try:
        state.result()
    except BaseException as exc:  # noqa: BLE001 - we classify whatever the task raised
        return is_transient(exc)
    return False
