"""Landing files and publishing days in worker processes (``IngestConfig.workers = 2``) against the serial ingest.

Two lakes take the same sources, one with ``workers = 1`` and one with ``workers = 2``, with the
run ids pinned (the quarantine rows carry them). Pass: every published Parquet file (poses and
quarantine) byte-identical, the catalog and the summary equal, one progress step per file and
per day; the files were landed and the days published in the workers, not in the ingesting process; a worker's
failure stops the pool and the next run converges.
"""

from __future__ import annotations

import dataclasses
import multiprocessing

import numpy as np
import pytest
from click.testing import CliRunner

from pincode.core.errors import ConfigError
from pincode.core.progress import Progress
from pincode.lake.catalog import open_catalog
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake
from tests.lake.helpers import lake_bytes, poses_frame, write

DAYS = ("2025-01-01", "2025-01-02", "2025-01-03", "2025-01-04")

CATALOG = {  # the catalog's rows, less the clock
    "files": "select * exclude (ingested_at) from files order by path, sha256",
    "file_days": "select * from file_days order by all",
    "partitions": "select * exclude (published_at) from partitions order by date",
    "dirty_days": "select * from dirty_days order by all",
    "runs": "select * exclude (started_at, finished_at) from runs order by run_id",
}


@pytest.fixture(autouse=True)
def pinned_run_ids(monkeypatch):
    """Run ids ``…-000001``, ``…-000002`` in each lake (the next after the lake's last), sorting in run order."""

    def next_id(now, previous=None):
        return f"20250101T000000.000000Z-{int(previous.rsplit('-', 1)[1]) + 1 if previous else 1:06d}"

    monkeypatch.setattr("pincode.lake.ingest.new_run_id", next_id)


def _source(src):
    """Four days of three robots in seven files: bad rows, exact and merged duplicates, a conflict."""
    for k, day in enumerate(DAYS):
        frame = poses_frame(day, robots=("r1", "r2", "r3"), seconds=30, start_s=60 * k)
        if k == 2:
            frame.loc[1, "x"] = np.nan  # not_finite
            frame.loc[2, "v"] = 50.0  # v_above_limit
        write(frame, src / f"poses_{day}.parquet")
    write(poses_frame(DAYS[1], robots=("r9", "r2"), seconds=10, start_s=60), src / "b" / f"fleet_b_{DAYS[1]}.csv")
    write(
        poses_frame(DAYS[2], robots=("r1", "r2", "r3"), seconds=5, start_s=120, controls=False),
        src / "b" / f"fleet_b_{DAYS[2]}.parquet",
    )  # copies without controls: merged
    conflict = poses_frame(DAYS[3], robots=("r1",), seconds=3, start_s=180).assign(y=-1.0)
    write(conflict, src / "b" / f"fleet_b_{DAYS[3]}.csv.gz")
    return src


def _catalog(lake) -> dict[str, list]:
    con = open_catalog(lake)
    try:
        return {name: con.execute(query).fetchall() for name, query in CATALOG.items()}
    finally:
        con.close()


def _summary(summary) -> dict:
    return {k: v for k, v in summary.to_dict().items() if k not in ("lake", "seconds")}


def _in_workers_only(monkeypatch):
    """Make landing a file or publishing a day in the ingesting process fail: the parallel run must
    leave both to its workers."""

    def refuse(what):
        def refused(*args, **kwargs):
            raise AssertionError(f"{what} in the ingesting process")

        return refused

    monkeypatch.setattr("pincode.lake.ingest.land_file", refuse("a file was landed"))
    monkeypatch.setattr("pincode.lake.ingest.publish_day", refuse("a day was published"))


def _both(src, tmp_path, config, monkeypatch) -> dict:
    """Ingest ``src`` into ``tmp_path/serial`` and, in workers, ``tmp_path/parallel``: name -> (summary, progress)."""
    out = {}
    for name, workers in (("serial", 1), ("parallel", 2)):
        with monkeypatch.context() as patch:
            if workers > 1:
                _in_workers_only(patch)
            progress = Progress("ingest", enabled=False)
            summary = ingest(src, tmp_path / name, dataclasses.replace(config, workers=workers), progress=progress)
        out[name] = summary, progress
    assert multiprocessing.active_children() == []  # the pool is gone
    return out


def test_two_workers_publish_the_serial_bytes_and_catalog(tmp_path, config, monkeypatch):
    src = _source(tmp_path / "src")
    runs = _both(src, tmp_path, config, monkeypatch)
    (serial, serial_progress), (parallel, parallel_progress) = runs["serial"], runs["parallel"]
    assert serial.days_published == DAYS and serial.rows_merged == 13  # 15 copies, 2 of bad rows
    assert serial.quarantined_by_rule == {"conflicting_duplicate": 6, "not_finite": 1, "v_above_limit": 1}
    expected = lake_bytes(tmp_path / "serial")
    assert {k.split("/")[0] for k in expected} == {"poses", "quarantine"}
    assert lake_bytes(tmp_path / "parallel") == expected
    assert _catalog(tmp_path / "parallel") == _catalog(tmp_path / "serial")
    assert _summary(parallel) == _summary(serial)
    assert parallel_progress.done == serial_progress.done == 7 + 4  # files, then days


def test_a_rerun_republishes_and_removes_days_as_the_serial_run(tmp_path, config, monkeypatch):
    """Also with small row groups and DuckDB's sort (the options reach the workers)."""
    config = dataclasses.replace(config, row_group_rows=7, memory_sort_rows=0)
    src = _source(tmp_path / "src")
    write(poses_frame("2025-01-08", robots=("r7",)), src / "fleet.csv")  # a name without a date
    for name in ("serial", "parallel"):  # the same lake twice
        ingest(src, tmp_path / name, config)
    write(poses_frame(DAYS[0], robots=("r1", "r4"), seconds=12), src / f"poses_{DAYS[0]}.parquet")  # changed
    write(poses_frame("2025-01-09", robots=("r7",)), src / "fleet.csv")  # moved: day 8 goes, day 9 comes
    runs = _both(src, tmp_path, config, monkeypatch)
    (serial, _), (parallel, _) = runs["serial"], runs["parallel"]
    assert serial.days_published == (DAYS[0], "2025-01-09") and serial.days_removed == ("2025-01-08",)
    assert lake_bytes(tmp_path / "parallel") == lake_bytes(tmp_path / "serial")
    assert _catalog(tmp_path / "parallel") == _catalog(tmp_path / "serial")
    assert _summary(parallel) == _summary(serial)


def test_a_failing_worker_stops_the_pool_and_the_next_run_converges(tmp_path, config, monkeypatch):
    src = _source(tmp_path / "src")
    ingest(src, tmp_path / "clean", config)
    parallel = dataclasses.replace(config, workers=2)
    monkeypatch.setenv("PINCODE_FAULT", "lake.publish.between_swaps:eio")  # each worker's first day fails
    with pytest.raises(OSError, match="injected at fault point lake.publish.between_swaps"):
        ingest(src, tmp_path / "lake", parallel)
    assert multiprocessing.active_children() == []
    assert not (tmp_path / "lake" / ".staging").exists()
    monkeypatch.delenv("PINCODE_FAULT")
    summary = ingest(src, tmp_path / "lake", parallel)
    assert summary.files_new == 0 and summary.days_published == DAYS
    poses = {k: v for k, v in lake_bytes(tmp_path / "lake").items() if k.startswith("poses/")}
    assert poses == {k: v for k, v in lake_bytes(tmp_path / "clean").items() if k.startswith("poses/")}
    tables = [_catalog(lake) for lake in (tmp_path / "lake", tmp_path / "clean")]
    assert tables[0]["dirty_days"] == []
    assert [r[:8] for r in tables[0]["partitions"]] == [r[:8] for r in tables[1]["partitions"]]  # less the run id
    query = "select * exclude (run_id) from quarantine order by all"  # the run that landed a row differs
    assert open_lake(tmp_path / "lake").sql(query).fetchall() == open_lake(tmp_path / "clean").sql(query).fetchall()


def test_a_failing_landing_worker_stops_the_pool_commits_nothing_and_the_next_run_converges(
    tmp_path, config, monkeypatch
):
    src = _source(tmp_path / "src")
    (src / "broken.csv").write_text("robot_id,ts\nr1,not-a-time\n")  # rejected whole, in a worker
    ingest(src, tmp_path / "clean", config)
    parallel = dataclasses.replace(config, workers=2)
    monkeypatch.setenv("PINCODE_FAULT", "lake.land.read@2:eio")  # a worker's second chunk read fails
    with pytest.raises(OSError, match="injected at fault point lake.land.read"):
        ingest(src, tmp_path / "lake", parallel)
    assert multiprocessing.active_children() == []
    assert not (tmp_path / "lake" / ".staging").exists()
    assert _catalog(tmp_path / "lake")["files"] == []  # nothing committed
    assert not any((tmp_path / "lake").glob("poses/**/*.parquet"))
    monkeypatch.delenv("PINCODE_FAULT")
    summary = ingest(src, tmp_path / "lake", parallel)
    assert summary.files_new == 8 and summary.days_published == DAYS
    assert summary.files_quarantined == 1
    poses = {k: v for k, v in lake_bytes(tmp_path / "lake").items() if k.startswith("poses/")}
    assert poses == {k: v for k, v in lake_bytes(tmp_path / "clean").items() if k.startswith("poses/")}


def test_a_daemonic_process_publishes_here_with_a_warning(tmp_path, config, monkeypatch, caplog):
    """A Dask worker is a daemon, which may not start processes: same bytes, serially, and it says so."""
    src = _source(tmp_path / "src")
    ingest(src, tmp_path / "serial", config)
    monkeypatch.setattr(multiprocessing.current_process(), "daemon", True)
    with caplog.at_level("WARNING", logger="pincode.lake"):
        ingest(src, tmp_path / "daemon", dataclasses.replace(config, workers=2))
    assert lake_bytes(tmp_path / "daemon") == lake_bytes(tmp_path / "serial")
    assert "workers = 2 ignored: this process is a daemon" in caplog.text


@pytest.mark.parametrize("workers", [0, -1, 2.5, True, "2"])
def test_a_bad_worker_count_is_refused_with_its_name(workers):
    with pytest.raises(ConfigError, match=r"workers must be a whole number of worker processes >= 1 .* got"):
        IngestConfig(workers=workers)


def test_the_ingest_cli_takes_workers_and_refuses_a_bad_count(tmp_path, monkeypatch):
    from pincode.cli.ingest import command

    src = _source(tmp_path / "src")
    result = CliRunner().invoke(command, [str(src), "--lake", str(tmp_path / "lake"), "--workers", "0"])
    assert result.exit_code != 0 and not (tmp_path / "lake").exists()
    assert "workers must be a whole number of worker processes >= 1 (1: no workers), got 0" in str(result.exception)
    seen = []

    def fake_ingest(source, lake, config, **kwargs):
        seen.append(config)
        raise RuntimeError("stop here")

    monkeypatch.setattr("pincode.lake.ingest.ingest", fake_ingest)
    CliRunner().invoke(command, [str(src), "--lake", str(tmp_path / "lake"), "--workers", "2", "--quiet"])
    CliRunner().invoke(command, [str(src), "--lake", str(tmp_path / "lake"), "--quiet"])
    assert [c.workers for c in seen] == [2, 1]  # the option, else the profile's
