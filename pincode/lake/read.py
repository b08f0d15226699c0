"""Reading one source file in bounded chunks, rejecting unreadable files with a named rule.

A file is rejected whole (:class:`FileRejected`) when it is empty, not in the format its suffix
says (a CSV renamed ``.parquet``), truncated, otherwise unreadable, or missing a required column
(names are case-sensitive; a renamed column counts as missing unless the column mapping,
:mod:`pincode.lake.columns`, names it; a mapped column the file lacks rejects it too). Extra columns
are dropped with a warning. Chunks are Arrow tables with the source's own column types under the
canonical column names; :mod:`pincode.lake.parse` turns them into typed rows.
"""

from __future__ import annotations

import csv
import dataclasses
import gzip
import io
from collections.abc import Iterator, Mapping

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from pincode.lake.columns import MissingColumns, Resolved, resolve
from pincode.lake.sources import SourceFile

PARQUET_MAGIC = b"PAR1"


class FileRejected(Exception):
    """A whole file is quarantined under ``rule`` (one of ``schemas.quarantine.FILE_RULES``)."""

    def __init__(self, rule: str, detail: str) -> None:
        super().__init__(f"{rule}: {detail}")
        self.rule, self.detail = rule, detail


@dataclasses.dataclass
class OpenedFile:
    """A readable source file: its usable columns and an iterator over chunks of rows."""

    columns: tuple[str, ...]
    """The canonical columns present, in :data:`pincode.lake.columns.CANONICAL` order."""
    extra: tuple[str, ...]
    """Source columns that are ignored (with a warning; docs/input-format.md)."""
    chunks: Iterator[pa.Table]
    """Tables of at most ``chunk_rows`` rows; raises :class:`FileRejected` if the file breaks mid-way."""


def _check_columns(src: SourceFile, names: list[str], mapping: Mapping[str, str]) -> Resolved:
    try:
        return resolve(names, mapping, src.path.name)
    except MissingColumns as exc:
        raise FileRejected("file_missing_columns", str(exc)) from exc


def _canonical(table: pa.Table, resolved: Resolved) -> pa.Table:
    """``table`` (the source columns of ``resolved``, in that order) under the canonical names."""
    if not resolved.renamed:
        return table
    return table.select(list(resolved.source)).rename_columns(list(resolved.canonical))


def open_source(src: SourceFile, chunk_rows: int, columns: Mapping[str, str] | None = None) -> OpenedFile:
    """Open ``src`` for chunked reading, or raise :class:`FileRejected` naming why it cannot be.

    ``columns``: the column mapping ``{canonical: source column}`` (``IngestConfig.columns``).
    """
    mapping = columns or {}
    if src.size_bytes == 0:
        raise FileRejected("file_empty", "the file has 0 bytes")
    if src.fmt == "parquet":
        return _open_parquet(src, chunk_rows, mapping)
    return _open_csv(src, chunk_rows, mapping)


def _open_parquet(src: SourceFile, chunk_rows: int, mapping: Mapping[str, str]) -> OpenedFile:
    with open(src.path, "rb") as handle:
        head = handle.read(4)
        handle.seek(max(src.size_bytes - 4, 0))
        tail = handle.read(4)
    if head != PARQUET_MAGIC:
        looks = "text (a CSV?)" if _looks_like_text(src) else "binary data"
        raise FileRejected(
            "file_wrong_format", f"not a Parquet file: no PAR1 magic at the start; it looks like {looks}"
        )
    if tail != PARQUET_MAGIC or src.size_bytes < 12:
        raise FileRejected(
            "file_truncated", f"Parquet file is truncated: no PAR1 footer magic ({src.size_bytes} bytes)"
        )
    try:
        parquet = pq.ParquetFile(src.path)
    except (pa.ArrowException, OSError) as exc:
        raise FileRejected("file_unreadable", f"cannot read the Parquet footer: {exc}") from exc
    resolved = _check_columns(src, parquet.schema_arrow.names, mapping)
    if parquet.metadata.num_rows == 0:
        raise FileRejected("file_empty", "the Parquet file has no rows")

    def chunks() -> Iterator[pa.Table]:
        try:
            for batch in parquet.iter_batches(batch_size=chunk_rows, columns=list(resolved.source)):
                yield _canonical(pa.Table.from_batches([batch]), resolved)
        except (pa.ArrowException, OSError) as exc:
            raise FileRejected("file_truncated", f"Parquet data is corrupt or truncated: {exc}") from exc
        finally:
            parquet.close()

    return OpenedFile(columns=resolved.canonical, extra=resolved.extra, chunks=chunks())


def _looks_like_text(src: SourceFile) -> bool:
    with open(src.path, "rb") as handle:
        sample = handle.read(512)
    try:
        sample.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return b"\x00" not in sample


def _csv_stream(src: SourceFile) -> io.BufferedIOBase:
    if src.path.name.lower().endswith(".gz"):
        return gzip.open(src.path, "rb")
    return open(src.path, "rb")


def _open_csv(src: SourceFile, chunk_rows: int, mapping: Mapping[str, str]) -> OpenedFile:
    try:
        with _csv_stream(src) as handle:
            first = handle.readline(1 << 20)
            more = handle.read(1)
        header = next(csv.reader([first.decode("utf-8")]), [])
    except (OSError, EOFError, UnicodeDecodeError, gzip.BadGzipFile) as exc:
        raise FileRejected("file_unreadable", f"cannot read a CSV header: {exc}") from exc
    header = [h.strip() for h in header]
    if not header or header == [""]:
        raise FileRejected("file_empty", "the CSV file has no header")
    resolved = _check_columns(src, header, mapping)
    if not more:
        raise FileRejected("file_empty", "the CSV file has a header but no rows")
    # Every column is read as text; parse.py converts with a fast path and a per-row fallback,
    # so one bad value quarantines its row rather than the whole file.
    convert = pacsv.ConvertOptions(
        column_types={c: pa.string() for c in header},
        include_columns=list(resolved.source),
        strings_can_be_null=True,
        null_values=[""],
        quoted_strings_can_be_null=False,
    )
    read = pacsv.ReadOptions(block_size=max(1 << 20, min(chunk_rows * 64, 1 << 28)))

    def chunks() -> Iterator[pa.Table]:
        stream = _csv_stream(src)
        try:
            reader = pacsv.open_csv(stream, read_options=read, convert_options=convert)
            pending: list[pa.RecordBatch] = []
            rows = 0
            for batch in reader:
                pending.append(batch)
                rows += batch.num_rows
                if rows >= chunk_rows:
                    yield _canonical(pa.Table.from_batches(pending), resolved)
                    pending, rows = [], 0
            if pending:
                yield _canonical(pa.Table.from_batches(pending), resolved)
        except (pa.ArrowException, OSError, EOFError, gzip.BadGzipFile, UnicodeDecodeError) as exc:
            rule = (
                "file_truncated"
                if isinstance(exc, EOFError) or "end of stream" in str(exc).lower()
                else "file_unreadable"
            )
            raise FileRejected(rule, f"CSV data cannot be read: {exc}") from exc
        finally:
            stream.close()

    return OpenedFile(columns=resolved.canonical, extra=resolved.extra, chunks=chunks())
