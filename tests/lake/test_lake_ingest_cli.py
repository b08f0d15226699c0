"""``pincode ingest`` end to end through the CLI: summary, JSON, progress, --month, errors."""

from __future__ import annotations

import json

from click.testing import CliRunner

from pincode.cli import main
from pincode.cli.ingest import command as ingest_command
from tests.lake.helpers import poses_frame, write


def test_ingest_cli_summary_and_json(tmp_path):
    src = tmp_path / "src"
    write(poses_frame("2025-01-03"), src / "poses_2025-01-03.parquet")
    write(poses_frame("2025-02-01"), src / "poses_2025-02-01.csv")
    (src / "poses_2025-01-04.parquet").write_bytes(b"robot_id,ts\n")
    runner = CliRunner()
    result = runner.invoke(ingest_command, [str(src), "--lake", str(tmp_path / "lake"), "--month", "2025-01"])
    assert result.exit_code == 0, result.output
    assert "days published: 1 (2025-01-03 .. 2025-01-03)" in result.stdout
    assert "quarantined by rule: file_wrong_format 1" in result.stdout
    assert "rows: 40 in, 40 kept, 0 duplicates dropped, 0 quarantined" in result.stdout
    assert "ingest: 2/2 files+days" in result.stderr
    assert "quarantined whole file: file_wrong_format" in result.stderr
    result = runner.invoke(ingest_command, [str(src), "--lake", str(tmp_path / "lake"), "--json", "-", "--quiet"])
    summary = json.loads(result.stdout)
    assert summary["files_unchanged"] == 2 and summary["files_new"] == 1
    assert summary["days_published"] == ["2025-02-01"]


def test_ingest_cli_user_errors_exit_2(tmp_path, capsys):
    for argv, code in (
        (["ingest", str(tmp_path / "nope"), "--lake", str(tmp_path / "lake")], 1),  # a DataError: exit 1
        (["ingest", str(tmp_path), "--month", "2025-13"], 2),
        (["ingest", str(tmp_path), "--month", "2025-01", "--from", "2025-01-02"], 2),
    ):
        try:
            main(argv)
        except SystemExit as exc:
            assert exc.code == code, argv
        else:
            raise AssertionError(f"{argv} did not fail")
    err = capsys.readouterr().err
    assert "error: source" in err and "error: --month: expected YYYY-MM" in err and "either --month or --from" in err


def test_a_second_ingest_is_refused_while_one_holds_the_lake(tmp_path):
    import subprocess
    import sys

    from pincode.lake.catalog import open_catalog

    write(poses_frame("2025-01-03"), tmp_path / "src" / "poses_2025-01-03.parquet")
    con = open_catalog(tmp_path / "lake")  # what a running ingest holds
    try:
        out = subprocess.run(
            [sys.executable, "-m", "pincode", "ingest", str(tmp_path / "src"), "--lake", str(tmp_path / "lake")],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        con.close()
    assert out.returncode == 1  # a DataError: exit status 1 (pincode.cli)
    assert "another ingest is running" in out.stderr
