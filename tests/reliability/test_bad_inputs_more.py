"""More bad input: a source file whose values changed after it was ingested, one robot's records in two
files over overlapping times, and a model artefact cut in half.

What the lake does with each is its documented rule (docs/lake.md, "What happens to a row"): a known
path with new content (by SHA-256, whatever its size and mtime) supersedes the old version and its
day is re-published from the new one; keys held by more than one row are kept once, the
earliest-ingested copy (by run, then path), identical copies dropped, copies that differ only by a
null merged, copies that disagree on a value all quarantined.

A file already corrupt at its first ingest cannot be told from real values (Parquet pages carry no
checksum by default: the bit flips of ``test_hostile_inputs.py``); what is caught is a change after
it. A published partition changed in place is not detected by any reader (nothing re-hashes it
against the catalog's ``partitions.content_sha256`` when reading); only ``lakecheck.invariants`` here.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch

from pincode.core.checksums import sha256_file
from pincode.core.errors import DataError
from pincode.core.stats import NormStats
from pincode.lake.catalog import open_catalog
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from tests.lake.helpers import lake_bytes, poses_frame, write
from tests.reliability.lakecheck import invariants

RELAXED = IngestConfig(quarantine_error_fraction=1.0, file_error_fraction=1.0)
DAYS = ("2026-02-02", "2026-02-03")


def _catalog(lake, sql, params=None):
    con = open_catalog(lake)
    try:
        return con.execute(sql, params or []).fetchall()
    finally:
        con.close()


def _poses(lake, sql, params=None):
    con = open_lake(lake)
    try:
        return con.execute(sql, params or []).fetchall()
    finally:
        con.close()


def _write_plain(frame: pd.DataFrame, path) -> None:
    """Parquet without compression or dictionaries: a changed float keeps the file's size."""
    pq.write_table(pa.Table.from_pandas(frame, preserve_index=False), path, compression="none", use_dictionary=False)


# --- a file whose values changed silently after it was ingested -----------------------------------------


def test_a_file_rewritten_with_other_values_is_caught_by_its_sha256_and_replaces_its_day(tmp_path):
    """Pass: a day's file re-delivered under the same path with one x changed, the same size and the
    same mtime (nothing but the bytes tell) is a changed file on the next ingest: the old version is
    ``superseded`` with a reason naming the new content, the new one ``ingested`` under its own
    SHA-256; its day is re-published with the new value and nothing else, the other day keeps its
    bytes, and the catalog's partition hashes are those of the published files."""
    src, lake = tmp_path / "src", tmp_path / "lake"
    src.mkdir()
    first = poses_frame(DAYS[0], robots=("r1", "r2"), seconds=30)
    path = src / f"poses_{DAYS[0]}.parquet"
    _write_plain(first, path)
    write(poses_frame(DAYS[1], robots=("r1", "r2"), seconds=30), src / f"poses_{DAYS[1]}.parquet")
    ingest(src, lake, RELAXED)
    before = lake_bytes(lake)
    old_sha, stat = sha256_file(path), path.stat()

    changed = first.copy()
    changed.loc[40, "x"] = changed.loc[40, "x"] + 0.5  # r2 at 10 s: 10.0 -> 10.5
    _write_plain(changed, path)
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert path.stat().st_size == stat.st_size and path.stat().st_mtime_ns == stat.st_mtime_ns
    new_sha = sha256_file(path)
    assert new_sha != old_sha

    summary = ingest(src, lake, RELAXED)
    assert (summary.files_changed, summary.files_unchanged, summary.days_published) == (1, 1, (DAYS[0],))
    versions = _catalog(
        lake, "select sha256, status, reason from files where path like '%' || ? order by ingested_at", [path.name]
    )
    assert [(sha, status) for sha, status, _ in versions] == [(old_sha, "superseded"), (new_sha, "ingested")]
    assert versions[0][2] == f"replaced by content {new_sha[:12]}"
    after = lake_bytes(lake)
    assert {k for k in before if before[k] != after[k]} == {f"poses/date={DAYS[0]}/part-0.parquet"}
    got = _poses(
        lake, "select robot_id, epoch(ts)::bigint % 86400, x from poses where date = ? order by all", [DAYS[0]]
    )
    seconds = (changed["ts"] - pd.Timestamp(DAYS[0], tz="UTC")).dt.total_seconds().astype(int)
    want = sorted(zip(changed["robot_id"], seconds, changed["x"]))
    assert got == [(r, int(s), float(x)) for r, s, x in want] and ("r2", 10, 10.5) in got
    for day, content_sha in _catalog(lake, "select strftime(date, '%Y-%m-%d'), content_sha256 from partitions"):
        assert content_sha == sha256_file(lake / "poses" / f"date={day}" / "part-0.parquet"), day
    assert invariants(lake) == []


# --- one robot's records in two files over overlapping times --------------------------------------------


def _overlapping(src, late_name: str | None = None):
    """r1 0..59 s in ``a/...``; r1 30..89 s (and r2) in ``b/...`` (or ``late_name``): of the 30 shared
    keys 27 identical, one (40 s) without v in ``a`` only, two (50, 51 s) with another x in ``b``."""
    a = poses_frame(DAYS[0], robots=("r0", "r1"), seconds=60).query("robot_id == 'r1'").reset_index(drop=True)
    a.loc[a["ts"].dt.second == 40, "v"] = np.nan
    b = poses_frame(DAYS[0], robots=("r0", "r1"), seconds=90).query("robot_id == 'r1'").reset_index(drop=True)
    b = b[b["ts"] >= pd.Timestamp(DAYS[0], tz="UTC") + pd.Timedelta(seconds=30)].copy()
    seconds = (b["ts"] - pd.Timestamp(DAYS[0], tz="UTC")).dt.total_seconds().astype(int)
    b.loc[seconds.isin([50, 51]), "x"] += 1.0
    b = pd.concat([b, poses_frame(DAYS[0], robots=("r2",), seconds=10)], ignore_index=True)
    write(a, src / "a" / f"poses_{DAYS[0]}.parquet")
    return src / (late_name or f"b/poses_{DAYS[0]}.parquet"), b


def _check_overlap(lake, kept_file: str, other_file: str):
    r1 = _poses(
        lake,
        "select epoch(ts)::bigint % 86400 as s, x, v, source_file from poses where robot_id = 'r1' order by s",
    )
    assert [s for s, *_ in r1] == [s for s in range(90) if s not in (50, 51)]  # one row per key; 50, 51 conflict
    by_s = {s: (x, v, f) for s, x, v, f in r1}
    assert by_s[40][:2] == (40.0, 1.0)  # r1 drives at 1 m/s along x: a's copy, with v merged in from b's
    assert all(by_s[s][2].endswith(kept_file) for s in range(30, 60) if s not in (50, 51))  # the earliest copy
    assert all(by_s[s][2].endswith(other_file) for s in range(60, 90))  # b's alone
    quarantined = _poses(
        lake,
        "select rule, action, count(*) from quarantine where robot_id = 'r1' group by all order by all",
    )
    assert quarantined == [
        ("conflicting_duplicate", "quarantined", 4),  # both copies of 50 s and of 51 s
        ("duplicate_exact", "dropped", 27),
        ("duplicate_merged", "dropped", 1),
    ]
    assert _poses(lake, "select count(*) from poses where robot_id = 'r2'") == [(10,)]
    assert invariants(lake) == []


def test_one_robot_in_two_files_of_one_delivery_is_kept_once_per_key_by_path_order(tmp_path):
    """Pass: both files in one run: 88 r1 rows (90 keys less the 2 conflicting), the shared keys kept
    from the first path (``a/...``), the null v of 40 s filled from the other copy, and every other
    copy accounted for: 27 exact duplicates and 1 merged dropped, 4 conflicting quarantined."""
    src = tmp_path / "src"
    b_path, b = _overlapping(src)
    write(b, b_path)
    summary = ingest(src, tmp_path / "lake", RELAXED)
    assert (summary.rows_in, summary.rows_kept, summary.rows_duplicate, summary.rows_merged) == (130, 98, 28, 1)
    assert summary.rows_quarantined == 4 and summary.quarantined_by_rule == {"conflicting_duplicate": 4}
    _check_overlap(tmp_path / "lake", f"a/poses_{DAYS[0]}.parquet", f"b/poses_{DAYS[0]}.parquet")


def test_one_robot_in_a_late_file_is_merged_into_its_day_keeping_the_earlier_run(tmp_path):
    """Pass: the second file arrives in a later run, under a path that sorts first (``0-late/...``):
    the day is re-published with the same outcome, and the shared keys are kept from the file of the
    earlier run, not from the earlier path."""
    src = tmp_path / "src"
    b_path, b = _overlapping(src, late_name=f"0-late/poses_{DAYS[0]}.parquet")
    ingest(src, tmp_path / "lake", RELAXED)
    assert _poses(tmp_path / "lake", "select count(*) from poses") == [(60,)]
    write(b, b_path)
    summary = ingest(src, tmp_path / "lake", RELAXED)
    assert (summary.files_new, summary.files_unchanged, summary.days_published) == (1, 1, (DAYS[0],))
    _check_overlap(tmp_path / "lake", f"a/poses_{DAYS[0]}.parquet", f"0-late/poses_{DAYS[0]}.parquet")


# --- a model artefact cut in half -----------------------------------------------------------------------


def test_a_truncated_model_artefact_is_refused_with_a_named_error(tmp_path):
    """Pass: a saved model whose weights.safetensors is cut in half does not load: a DataError naming
    the file, its SHA-256 check and the truncation; and where config.json was rewritten to match the
    cut file (a copy tool that re-hashed it), the safetensors reader's refusal, also a DataError."""
    torch.manual_seed(0)
    model = PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8), NormStats(x_mean=1.0, y_mean=2.0, pos_std=3.0))
    folder = save_artifact(model, tmp_path / "model")
    weights = folder / "weights.safetensors"
    data = weights.read_bytes()
    weights.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match=r"weights\.safetensors does not match the SHA-256 .*truncated") as exc:
        load_artifact(folder)
    assert str(folder) in str(exc.value) and f"{len(data) // 2} bytes" in str(exc.value)

    config = folder / "config.json"
    document = json.loads(config.read_text())
    document["weights_sha256"] = sha256_file(weights)
    config.write_text(json.dumps(document))
    with pytest.raises(DataError, match=r"weights\.safetensors is not a readable safetensors file"):
        load_artifact(folder)
