"""The optional plans table: validated per file, bad rows quarantined by rule, files without issued_ts refused
whole, through the library and ``pincode ingest --plans``."""

from __future__ import annotations

import json

import pandas as pd
import pyarrow.parquet as pq
from click.testing import CliRunner

from pincode.cli import cli
from pincode.lake.plans import ingest_plans, ingest_sources, read_lake_plans

HEADER = "robot_id,task_id,waypoint,x,y,theta,planned_ts,issued_ts,kind\n"


def _write(folder, name, rows, header=HEADER):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(header + "".join(rows), encoding="utf-8")


def test_bad_rows_are_quarantined_by_rule_and_good_rows_kept(tmp_path):
    src = tmp_path / "plans"
    _write(
        src,
        "plans_a.csv",
        [
            "R1,1,0,1.0,2.0,0.0,2026-01-05T08:00:10Z,2026-01-05T08:00:00Z,fetch\n",
            "R1,1,1,5.0,2.0,1.57,2026-01-05T08:00:20Z,2026-01-05T08:00:00Z,fetch\n",
            "R1,2,0,5.0,2.0,1.57,2026-01-05T08:00:30Z,2026-01-05T08:00:40Z,carry\n",  # issued after planned
            ",3,0,5.0,2.0,1.57,2026-01-05T08:00:30Z,2026-01-05T08:00:00Z,carry\n",  # no robot
            "R2,4,0,nan,2.0,0.0,2026-01-05T08:00:30Z,2026-01-05T08:00:00Z,park\n",  # not finite
            "R2,4,1,1.0,2.0,0.0,yesterday,2026-01-05T08:00:00Z,park\n",  # unreadable time
            "R2,4,2,1.0,2.0,0.0,1767600100,1767600000,park\n",  # epoch seconds are fine
        ],
    )
    _write(
        src,
        "plans_b.csv",
        ["R1,1,0,1.0,2.0,0.0,2026-01-05T08:00:10Z\n"],
        header="robot_id,task_id,waypoint,x,y,theta,planned_ts\n",
    )
    result = ingest_plans(src, tmp_path / "lake", run_id="r1")
    assert result.files == 2 and result.rows_kept == 3
    assert result.rows_quarantined == {
        "ts_unparseable": 1,
        "missing_robot_id": 1,
        "not_finite": 1,
        "issued_after_planned": 1,
        "missing_columns": 1,
    }
    assert "issued_ts" in result.refused[str(src / "plans_b.csv")]
    kept = read_lake_plans(tmp_path / "lake", pd.Timestamp("2026-01-05").date(), pd.Timestamp("2026-01-05").date())
    assert list(kept["robot_id"]) == ["R1", "R1", "R2"]
    assert kept["planned_s"].iloc[2] == 1767600100.0 and kept["issued_s"].iloc[2] == 1767600000.0
    quarantine = pq.read_table(tmp_path / "lake" / "quarantine_plans" / "date=2026-01-05" / "part-plans_a.parquet")
    assert sorted(quarantine.column("rule").to_pylist()) == ["issued_after_planned", "missing_robot_id", "not_finite"]
    assert set(quarantine.column("run_id").to_pylist()) == {"r1"}
    assert (tmp_path / "lake" / "quarantine_plans" / "undated" / "part-plans_a.parquet").is_file()
    # the same file again leaves its parts untouched: same rows, no duplicates, not even a new mtime
    part = tmp_path / "lake" / "plans" / "date=2026-01-05" / "part-plans_a.parquet"
    mtime = part.stat().st_mtime_ns
    again = ingest_plans(src, tmp_path / "lake")
    assert part.stat().st_mtime_ns == mtime
    assert again.rows_kept == 3
    kept2 = read_lake_plans(tmp_path / "lake", pd.Timestamp("2026-01-05").date(), pd.Timestamp("2026-01-05").date())
    assert kept2.equals(kept)


def test_ingest_reads_the_simulators_sibling_plans_folder(tmp_path):
    runner = CliRunner()
    out = tmp_path / "sim"
    res = runner.invoke(cli, ["simulate", "--robots", "3", "--days", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    lake = tmp_path / "lake"
    res = runner.invoke(cli, ["ingest", str(out / "poses"), "--lake", str(lake), "--quiet", "--json", "-"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    plan_rows = pq.read_table(next((out / "plans").glob("*.parquet"))).num_rows
    assert doc["plans"]["rows_kept"] == plan_rows > 0
    res = runner.invoke(
        cli, ["ingest", str(out / "poses"), "--lake", str(tmp_path / "l2"), "--plans", "none", "--quiet"]
    )
    assert res.exit_code == 0 and not (tmp_path / "l2" / "plans").exists()


def test_ingest_of_the_simulators_output_folder_reads_poses_and_plans_apart(tmp_path):
    """``pincode ingest OUT`` on ``pincode simulate --out OUT``: the poses from OUT/poses, the plans from
    OUT/plans, and no plan file read (and refused) as a pose file."""
    runner = CliRunner()
    out = tmp_path / "sim"
    res = runner.invoke(cli, ["simulate", "--robots", "3", "--days", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    from_root = runner.invoke(cli, ["ingest", str(out), "--lake", str(tmp_path / "a"), "--quiet", "--json", "-"])
    from_poses = runner.invoke(
        cli, ["ingest", str(out / "poses"), "--lake", str(tmp_path / "b"), "--quiet", "--json", "-"]
    )
    assert from_root.exit_code == 0 and from_poses.exit_code == 0, from_root.output + from_poses.output
    root, poses = json.loads(from_root.stdout), json.loads(from_poses.stdout)
    plan_rows = pq.read_table(next((out / "plans").glob("*.parquet"))).num_rows
    assert root["plans"]["rows_kept"] == poses["plans"]["rows_kept"] == plan_rows > 0
    for key in ("files_seen", "files_quarantined", "rows_in", "rows_kept", "rows_quarantined", "quarantined_by_rule"):
        assert root[key] == poses[key], key
    parts = sorted((tmp_path / "a" / "quarantine").rglob("*.parquet"))
    sources = {f for part in parts for f in pq.read_table(part).column("source_file").to_pylist()}
    assert sources and not [f for f in sources if "/plans/" in f]


def test_ingest_sources_resolves_the_simulators_layout_for_the_cli_and_the_flow(tmp_path):
    """The one resolution both ``pincode ingest`` (``--plans`` absent: None) and the ingest flow (``""``) use."""
    out = tmp_path / "sim"
    (out / "poses").mkdir(parents=True)
    (out / "plans").mkdir()
    for default in (None, ""):
        assert ingest_sources(out, default) == (str(out / "poses"), out / "plans")
        assert ingest_sources(out / "poses", default) == (str(out / "poses"), out / "plans")
        assert ingest_sources(tmp_path / "elsewhere", default) == (str(tmp_path / "elsewhere"), None)
    assert ingest_sources(out, "none") == (str(out / "poses"), None)
    assert ingest_sources(out / "poses", str(tmp_path / "p")) == (str(out / "poses"), tmp_path / "p")
