"""Output files: DESIGN §2 schema, one file per day, determinism, CSV, atomic names."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from pincode.sim import SimConfig, simulate


def test_pose_file_has_the_design_schema(small_run):
    files = small_run.pose_files()
    assert [f.name for f in files] == ["poses_2026-01-05.parquet"]
    table = pq.read_table(files[0])
    assert table.schema.names == ["robot_id", "ts", "x", "y", "theta", "v", "omega"]
    assert table.schema.field("robot_id").type == pa.string()
    assert table.schema.field("ts").type == pa.timestamp("us", tz="UTC")
    for c in ("x", "y", "theta", "v", "omega"):
        assert table.schema.field(c).type == pa.float64()
    assert table.num_rows == small_run.rows
    assert sorted(set(table.column("robot_id").to_pylist())) == [f"R{r:03d}" for r in range(8)]
    # one day, about 86400 records per robot (drops and duplicates change it by ~1 %)
    assert 0.95 * 8 * 86400 < table.num_rows < 8 * 86400
    ts = table.column("ts").cast("int64").to_numpy()
    assert ts.min() >= 1767571200 * 10**6 and ts.max() < (1767571200 + 86400) * 10**6


def test_plans_have_waypoints_with_kinds(small_run):
    plans = pq.read_table(small_run.out_dir / "plans" / "plans_2026-01-05.parquet")
    assert plans.schema.names == [
        "robot_id",
        "task_id",
        "waypoint",
        "x",
        "y",
        "theta",
        "planned_ts",
        "kind",
        "issued_ts",
    ]
    kinds = set(plans.column("kind").to_pylist())
    assert {"fetch", "carry", "dwell", "return", "park"} <= kinds
    assert plans.num_rows == small_run.plan_rows > 100


def test_same_seed_gives_identical_bytes_and_other_seed_differs(tmp_path, small_config, small_run):
    again = simulate(dataclasses.replace(small_config, workers=2), tmp_path / "again")
    for sub, name in (("poses", "poses_2026-01-05.parquet"), ("plans", "plans_2026-01-05.parquet")):
        assert (again.out_dir / sub / name).read_bytes() == (small_run.out_dir / sub / name).read_bytes()
    other = simulate(SimConfig(robots=2, days=1, seed=4, workers=1), tmp_path / "other")
    first = simulate(SimConfig(robots=2, days=1, seed=3, workers=1), tmp_path / "first")
    assert other.pose_files()[0].read_bytes() != first.pose_files()[0].read_bytes()
    assert not list(tmp_path.rglob(".tmp-*"))


def test_csv_format_writes_iso_timestamps(tmp_path):
    run = simulate(SimConfig(robots=2, days=2, seed=1, workers=1, format="csv", start="2026-02-27"), tmp_path)
    assert [f.name for f in run.pose_files()] == ["poses_2026-02-27.csv", "poses_2026-02-28.csv"]
    table = pacsv.read_csv(run.pose_files()[0], convert_options=pacsv.ConvertOptions(column_types={"ts": pa.string()}))
    assert table.schema.names == ["robot_id", "ts", "x", "y", "theta", "v", "omega"]
    first = table.column("ts")[0].as_py()
    assert first.startswith("2026-02-27T00:00:") and first.endswith("Z")


def test_a_crash_while_writing_leaves_no_complete_looking_file(tmp_path, monkeypatch):
    """Pass: the Parquet writer dies (disk full) after writing half a file under the name it was
    given; the error reaches the caller, that name was a temporary one, not the day's file, and no
    file is left anywhere: not the half file, not a day's file."""
    import pincode.sim.writer as writer

    written = []

    def boom(table, where, *args, **kwargs):
        written.append(Path(where))
        Path(where).write_bytes(b"PAR1" + b"\0" * 1000)  # half a file, then the disk is full
        raise OSError("disk full")

    monkeypatch.setattr(writer.pq, "write_table", boom)
    with pytest.raises(OSError, match="disk full"):
        simulate(SimConfig(robots=1, days=1, workers=1), tmp_path)
    assert len(written) == 1 and written[0].parent.is_relative_to(tmp_path)
    assert written[0].name.startswith(".tmp-poses_")  # a hidden temporary name, not the day's file
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]


def test_every_motion_is_covered_by_a_plan_issued_before_it(small_run, small_config):
    """``issued_ts`` is when a plan part became known: no waypoint is issued after its planned arrival,
    every second of true motion lies inside a plan part issued at or before it, and robots are at rest
    when a part is issued (parts start from rest)."""
    from pincode.sim.truth import true_day_1hz

    plans = pq.read_table(small_run.out_dir / "plans" / "plans_2026-01-05.parquet").to_pandas()
    day0 = pd.Timestamp("2026-01-05", tz="UTC")
    issued = (plans["issued_ts"] - day0).dt.total_seconds().to_numpy()
    planned = (plans["planned_ts"] - day0).dt.total_seconds().to_numpy()
    assert (issued <= planned).all()
    assert (issued >= 0).all() and (planned < 86400 + 600).all()
    truth = true_day_1hz(small_config, 0)
    checked = 0
    for r in range(small_config.robots):
        mine = plans["robot_id"].to_numpy() == f"R{r:03d}"
        parts = pd.DataFrame({"issued": issued[mine], "planned": planned[mine]}).groupby("issued")["planned"].max()
        moving = np.flatnonzero(np.abs(truth[r, :, 3]) > 0.05)
        # the part known at second s: the latest issued at or before s; it must still run at s
        k = np.searchsorted(parts.index.to_numpy(), moving, side="right") - 1
        assert (k >= 0).all(), f"R{r:03d} moves before its first plan part was issued"
        assert (parts.to_numpy()[k] >= moving - 1).all(), f"R{r:03d} moves outside every known plan part"
        at_issue = np.clip(np.round(parts.index.to_numpy()).astype(int), 0, 86399)
        assert np.median(np.abs(truth[r, at_issue, 3])) < 0.05
        checked += moving.size
    assert checked > 1000
