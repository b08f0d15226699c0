"""``pincode sql`` is read-only for real: writes, attachments, extensions, settings and files outside
the lake are refused with a one-line error, nothing is created, and the lake's bytes do not change."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import duckdb
import pytest
from click.testing import CliRunner

from pincode.cli.sql import command as sql_command
from pincode.core.errors import PincodeError
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.readonly import lock_read_only
from pincode.lake.views import open_lake
from tests.lake.helpers import poses_frame, write


@pytest.fixture(scope="module")
def lake(tmp_path_factory) -> Path:
    """One day, two robots x 20 s (40 poses)."""
    root = tmp_path_factory.mktemp("readonly")
    write(poses_frame("2025-01-03"), root / "src" / "poses_2025-01-03.parquet")
    ingest(root / "src", root / "lake", IngestConfig())
    return root / "lake"


def every_file(root: Path) -> dict[str, str]:
    """Relative path -> SHA-256 of every file under ``root`` (catalog included)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _refused(lake: Path, statement: str) -> str:
    """Run ``statement`` through the CLI; assert it fails with a one-line PincodeError; return it."""
    result = CliRunner().invoke(sql_command, [statement, "--lake", str(lake)])
    assert result.exit_code != 0, (statement, result.output)
    assert isinstance(result.exception, PincodeError), (statement, repr(result.exception))
    message = str(result.exception)
    assert "\n" not in message, message
    return message


ATTEMPTS = [
    ("copy (select 1 as a) to '{out}/x.csv'", "refused COPY (", "x.csv"),
    ("copy (select * from poses) to '{lake}/poses/date=2025-01-03/part-1.parquet'", "refused COPY (", None),
    ("copy (select 1 as a) to '{lake}/x.csv'", "refused COPY (", None),
    ("explain analyze copy (select 1 as a) to '{lake}/x.csv'", "refused EXPLAIN of COPY (", None),
    ("attach '{out}/x.duckdb' as other", "refused ATTACH (", "x.duckdb"),
    ("install httpfs", "refused INSTALL/LOAD (", None),
    ("load httpfs", "refused INSTALL/LOAD (", None),
    ("create table t as select 1 as a", "refused CREATE (", None),
    ("create or replace view poses as select 1 as a", "refused CREATE (", None),
    ("set enable_external_access = true", "refused SET (", None),
    ("export database '{out}/dump'", "refused EXPORT (", "dump"),
    ("select 1; copy (select 1 as a) to '{out}/y.csv'", "runs one statement; got 2", "y.csv"),
    ("select * from read_csv('/etc/passwd')", "reads only the lake", None),
    ("select * from read_csv('{lake}/../src/../../../../../../etc/passwd')", "reads only the lake", None),
    ("select * from read_parquet('{src}/*.parquet')", "reads only the lake", None),
]


@pytest.mark.parametrize("template, expected, created", ATTEMPTS, ids=[a[0].split(" (")[0][:40] for a in ATTEMPTS])
def test_write_and_escape_attempts_are_refused_and_touch_nothing(lake, tmp_path, template, expected, created):
    before = every_file(lake)
    statement = template.format(out=tmp_path.as_posix(), lake=lake.as_posix(), src=(lake.parent / "src").as_posix())
    message = _refused(lake, statement)
    assert expected in message, message
    if created:
        assert not (tmp_path / created).exists()
    assert list(tmp_path.iterdir()) == []
    assert every_file(lake) == before


def test_the_engine_lock_holds_without_the_statement_check(lake, tmp_path):
    """Defence in depth: on a locked connection DuckDB itself refuses files outside the lake,
    attaching, loading and changing settings, while the views over the lake's Parquet still read."""
    con = open_lake(lake)
    try:
        lock_read_only(con, lake)
        assert con.sql("select count(*) from poses").fetchall() == [(40,)]
        for statement in (
            f"copy (select 1 as a) to '{tmp_path.as_posix()}/x.csv'",
            f"attach '{tmp_path.as_posix()}/x.duckdb' as other",
            "select * from read_csv('/etc/passwd')",
            "load httpfs",
        ):
            with pytest.raises(duckdb.PermissionException):
                con.execute(statement)
        for statement in (
            "set enable_external_access = true",
            "set lock_configuration = false",
            "set allowed_directories = ['/']",
        ):
            with pytest.raises(duckdb.InvalidInputException, match="locked"):
                con.execute(statement)
    finally:
        con.close()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "statement",
    [
        "select count(*) as n from poses",
        "from poses select robot_id, count(*) as n group by all order by 1",
        "describe poses",
        "summarize poses",
        "show tables",
        "with q as (select * from quarantine) select count(*) as n from q",
        "explain select count(*) from poses",
        "explain analyze select count(*) from poses",
    ],
)
def test_read_statements_still_run(lake, statement):
    before = every_file(lake)
    result = CliRunner().invoke(sql_command, [statement, "--lake", str(lake), "--format", "csv"])
    assert result.exit_code == 0, (statement, result.output, repr(result.exception))
    assert result.output.strip()
    assert every_file(lake) == before


def test_named_analyst_queries_run_on_the_locked_connection(lake):
    for name in ("quality_daily", "activity_per_minute", "distance_per_robot_day", "top_movers"):
        result = CliRunner().invoke(sql_command, ["--name", name, "--lake", str(lake), "--format", "csv"])
        assert result.exit_code == 0, (name, result.output, repr(result.exception))


def test_the_cli_prints_one_error_line_and_exits_2(lake, tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pincode",
            "sql",
            f"copy (select 1) to '{tmp_path.as_posix()}/x.csv'",
            "--lake",
            str(lake),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        "error: pincode sql is read-only: refused COPY "
        "(it runs only SELECT, DESCRIBE, SHOW, SUMMARIZE and EXPLAIN of a SELECT)"
    ]
    assert list(tmp_path.iterdir()) == []
