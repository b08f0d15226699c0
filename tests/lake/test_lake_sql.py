"""The views and the analyst SQL files on a hand-checked tiny lake; ``pincode sql`` formats and params."""

from __future__ import annotations

import datetime as dt
import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from pincode.cli.sql import command as sql_command
from pincode.cli.sql import statement_params
from pincode.lake.catalog import open_catalog
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake, view_names
from tests.lake.helpers import write

DAY3 = pd.Timestamp("2025-01-03", tz="UTC")
DAY4 = pd.Timestamp("2025-01-04", tz="UTC")


def _rows(robot, t0, seconds, xs, v):
    return pd.DataFrame(
        {
            "robot_id": robot,
            "ts": [t0 + pd.Timedelta(seconds=s) for s in seconds],
            "x": xs,
            "y": 0.0,
            "theta": 0.0,
            "v": v,
            "omega": 0.0,
        }
    )


@pytest.fixture(scope="module")
def tiny_lake(tmp_path_factory):
    """By hand: day 3: r1 1 m/s for 10 s (+ one inf row), r2 parked with an 8 s gap (+ one exact
    duplicate), o'brien 0.5 m/s in minute 1 without odometry; day 4: r1 at 2 m/s for 4 s."""
    root = tmp_path_factory.mktemp("tiny")
    r1 = _rows("r1", DAY3, range(12), [float(t) for t in range(11)] + [np.inf], 1.0)
    r2 = _rows("r2", DAY3, [0, 0, 1, 9, 10], 0.0, 0.0)
    ob = _rows("o'brien", DAY3, [60, 61, 62], [0.0, 0.5, 1.0], np.nan)
    write(pd.concat([r1, r2, ob]), root / "src" / "poses_2025-01-03.parquet")
    write(_rows("r1", DAY4, range(5), [0.0, 2, 4, 6, 8], 2.0), root / "src" / "poses_2025-01-04.csv")
    ingest(root / "src", root / "lake", _config())
    return root / "lake"


def _config():
    from pincode.lake.config import IngestConfig

    return IngestConfig(quarantine_error_fraction=1.0)


def _named(lake, name, **params):
    from pincode.cli.sql import run_query
    from pincode.core.sqlfiles import load_sql

    return run_query(lake, load_sql(name), {k: str(v) for k, v in params.items()})[1]


def test_quality_daily(tiny_lake):
    rows = _named(tiny_lake, "quality_daily")
    assert rows == [
        (dt.date(2025, 1, 3), 18, 3, 1, 8.0, 1, 1, "not_finite 1"),
        (dt.date(2025, 1, 4), 5, 1, 0, 1.0, 0, 0, None),
    ]


def test_activity_per_minute(tiny_lake):
    rows = [(m.isoformat(), n, k, f) for m, n, k, f in _named(tiny_lake, "activity_per_minute")]
    assert rows == [
        ("2025-01-03T00:00:00+00:00", 2, 1, 0.5),
        ("2025-01-03T00:01:00+00:00", 1, 1, 1.0),
        ("2025-01-04T00:00:00+00:00", 1, 1, 1.0),
    ]
    rows = _named(tiny_lake, "activity_per_minute", start="2025-01-04", end="2025-01-05")
    assert len(rows) == 1


def test_distance_per_robot_day(tiny_lake):
    assert _named(tiny_lake, "distance_per_robot_day") == [
        (dt.date(2025, 1, 3), "o'brien", 1.0, 3, 0),
        (dt.date(2025, 1, 3), "r1", 10.0, 11, 0),
        (dt.date(2025, 1, 3), "r2", 0.0, 4, 0),
        (dt.date(2025, 1, 4), "r1", 8.0, 5, 0),
    ]


def test_top_movers(tiny_lake):
    assert _named(tiny_lake, "top_movers", n=2) == [("r1", 18.0, 16), ("o'brien", 1.0, 3)]
    assert _named(tiny_lake, "top_movers", n=5, start="2025-01-04", end="2025-01-05") == [("r1", 8.0, 5)]


def test_robot_id_with_a_quote_as_a_parameter(tiny_lake):
    result = CliRunner().invoke(
        sql_command,
        [
            "select count(*) as n, max(x) as x from poses where robot_id = $robot",
            "--lake",
            str(tiny_lake),
            "--param",
            "robot=o'brien",
            "--format",
            "json",
        ],
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.output) == [{"n": 3, "x": 1.0}]


def test_formats(tiny_lake):
    query = "select date, count(*) as rows from poses group by 1 order by 1"
    table = CliRunner().invoke(sql_command, [query, "--lake", str(tiny_lake)]).output
    assert table.splitlines() == [
        "date        rows",
        "----------  ----",
        "2025-01-03    18",
        "2025-01-04     5",
        "(2 rows)",
    ]
    csv = CliRunner().invoke(sql_command, [query, "--lake", str(tiny_lake), "--format", "csv"]).output
    assert csv.splitlines() == ["date,rows", "2025-01-03,18", "2025-01-04,5"]


def test_missing_and_unused_params_are_clear_errors(tiny_lake):
    from pincode.core.errors import PincodeError

    result = CliRunner().invoke(sql_command, ["select $a", "--lake", str(tiny_lake)])
    assert isinstance(result.exception, PincodeError) and "--param a=..." in str(result.exception)
    result = CliRunner().invoke(sql_command, ["select 1", "--lake", str(tiny_lake), "--param", "b=1"])
    assert "not used by the query" in str(result.exception)
    assert statement_params("select '$x' -- $y\n, $z::int") == ["z"]


def test_views_exist_empty_with_columns_on_a_new_lake(tmp_path):
    con = open_lake(tmp_path)
    assert {"poses", "quarantine"} <= set(view_names())
    assert con.sql("select count(*) from poses").fetchall() == [(0,)]
    assert [c[0] for c in con.sql("describe quarantine").fetchall()][:3] == ["date", "action", "rule"]
    types = dict((c[0], c[1]) for c in con.sql("describe poses").fetchall())
    assert types["ts"] == "TIMESTAMP WITH TIME ZONE" and types["date"] == "DATE"


def test_view_columns_match_the_empty_declaration(tiny_lake, tmp_path):
    full = open_lake(tiny_lake)
    empty = open_lake(tmp_path)
    for name in ("poses", "quarantine"):
        assert full.sql(f"describe {name}").fetchall() == empty.sql(f"describe {name}").fetchall()


def test_sql_runs_while_an_ingest_holds_the_catalog(tiny_lake):
    con = open_catalog(tiny_lake)  # what a running ingest holds: the catalog, read-write
    try:
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "pincode",
                "sql",
                "select count(*) as n from poses",
                "--lake",
                str(tiny_lake),
                "--format",
                "csv",
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        con.close()
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == ["n", "23"]


def test_readme_sql_examples_run_with_the_shown_columns(tiny_lake):
    import shlex
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Querying the lake", 1)[1]
    lines = section.splitlines()
    examples = [(i, ln[2:]) for i, ln in enumerate(lines) if ln.startswith("$ pincode sql")]
    assert len(examples) >= 3
    for i, cmd in examples:
        argv = shlex.split(cmd)[2:]
        argv[argv.index("--lake") + 1] = str(tiny_lake)
        result = CliRunner().invoke(sql_command, argv)
        assert result.exit_code == 0, (cmd, result.output)
        assert result.output.splitlines()[0].split() == lines[i + 1].split(), cmd


def test_catalog_file_carries_the_views(tiny_lake):
    from pincode.lake.duck import connect

    con = connect(tiny_lake / "catalog.duckdb", read_only=True)
    try:
        assert con.sql("select count(*) from poses").fetchall() == [(23,)]
        assert con.sql("select count(*) from files where status = 'ingested'").fetchall() == [(2,)]
    finally:
        con.close()
