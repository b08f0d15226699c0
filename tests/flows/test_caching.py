"""Cache keys (hashed, input- and code-sensitive) and the transient-only retry rule."""

import dataclasses
import os
import re

from flows.caching import content_hash, digest, files_fingerprint, is_transient, lake_snapshot
from pincode.core.errors import ConfigError, DataError


@dataclasses.dataclass(frozen=True)
class Cfg:
    a: int = 1


def test_digest_is_a_path_safe_hash_of_canonical_inputs(tmp_path):
    key = digest("ingest", tmp_path / "x/y", Cfg())
    assert re.fullmatch(r"[0-9a-f]{64}", key)
    assert key == digest("ingest", tmp_path / "x/y", Cfg(a=1))
    assert key != digest("ingest", tmp_path / "x/y", Cfg(a=2))
    assert digest({"b": 1, "a": 2}) == digest({"a": 2, "b": 1})


def test_fingerprints_follow_the_files(tmp_path):
    part = tmp_path / "lake" / "poses" / "date=2026-01-05"
    part.mkdir(parents=True)
    (part / "part-0.parquet").write_bytes(b"one")
    (part / ".tmp-part.parquet").write_bytes(b"staging is ignored")
    snap, content = lake_snapshot(tmp_path / "lake", "poses"), content_hash(tmp_path / "lake", ["poses"])
    assert lake_snapshot(tmp_path / "lake", "poses", ["2026-01-06"]) != snap  # other day: no files
    (part / "part-0.parquet").write_bytes(b"two!")
    assert lake_snapshot(tmp_path / "lake", "poses") != snap
    assert content_hash(tmp_path / "lake", ["poses"]) != content

    # files_fingerprint: the set of files, each one's name, size and mtime, not the order given
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    a.write_bytes(b"aaaa")
    b.write_bytes(b"bbbb")
    os.utime(a, ns=(10**18, 10**18))
    os.utime(b, ns=(10**18, 10**18))
    both = files_fingerprint([a, b])
    assert re.fullmatch(r"[0-9a-f]{64}", both) and files_fingerprint([b, a]) == both
    assert files_fingerprint([a]) != both and files_fingerprint([]) not in (both, files_fingerprint([a]))
    b.write_bytes(b"bbbbb")  # size
    os.utime(b, ns=(10**18, 10**18))
    assert files_fingerprint([a, b]) != both
    b.write_bytes(b"bbbb")
    os.utime(b, ns=(10**18, 10**18))
    assert files_fingerprint([a, b]) == both  # back to the same name, size and mtime
    os.utime(b, ns=(10**18 + 1, 10**18 + 1))  # mtime alone
    assert files_fingerprint([a, b]) != both
    os.utime(b, ns=(10**18, 10**18))
    c = tmp_path / "c.parquet"
    b.rename(c)  # name alone
    assert files_fingerprint([a, c]) != both


def test_only_transient_errors_are_retried():
    assert is_transient(ConnectionError("reset")) and is_transient(TimeoutError())
    assert is_transient(OSError(5, "I/O error"))
    for exc in (
        DataError("bad row"),
        ConfigError("bad field"),
        FileNotFoundError("x"),
        PermissionError("x"),
        ValueError("bug"),
        KeyError("bug"),
        None,
    ):
        assert not is_transient(exc)
    from mlflow.exceptions import MlflowException, RestException

    assert is_transient(RestException({"error_code": "INTERNAL_ERROR", "message": "db down"}))
    assert not is_transient(RestException({"error_code": "INVALID_PARAMETER_VALUE", "message": "bad name"}))
    assert not is_transient(MlflowException("nope"))
