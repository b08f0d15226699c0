"""The logged records: irregular timing, drift of the logged controls, fleet mobility, bad rows."""

from __future__ import annotations

import pyarrow.parquet as pq

from pincode.sim.stats import load_poses, mobile_fraction, record_intervals, unicycle_drift


def test_logging_is_irregular_with_per_robot_phases(small_run):
    rec = load_poses(small_run.out_dir / "poses")
    stats = record_intervals(rec)
    assert stats["share_not_whole_second"] > 0.99
    assert stats["robot_phase_spread_s"] > 0.2
    p = stats["percentiles_s"]
    assert 0.95 < p["50"] < 1.05 and p["5"] < 0.85 and p["95"] > 1.15
    assert 0.001 < stats["share_over_2s"] < 0.05  # drops and outages


def test_duplicates_and_corrupt_rows_are_present(small_run):
    table = pq.read_table(small_run.pose_files()[0]).to_pandas()
    assert table.duplicated(["robot_id", "ts"]).sum() > 100
    bad = table[["x", "y", "theta", "v"]].isna().any(axis=1) | (table["x"].abs() > 1e4) | (table["v"].abs() > 5)
    assert 10 < bad.sum() < 0.002 * len(table)


def test_unicycle_drift_is_non_trivial_but_physical(small_run):
    rec = load_poses(small_run.out_dir / "poses")
    drift = unicycle_drift(rec, horizons_s=(10, 60))
    d10, d60 = drift["10s"]["mean_m_moving"], drift["60s"]["mean_m_moving"]
    assert 0.05 < d10 < d60  # the logged controls do not reproduce the poses
    assert d60 > 0.3
    assert d60 < 20.0  # but stay far below v_max * 60 s = 90 m


def test_at_most_about_half_the_fleet_moves_in_a_minute(small_run):
    rec = load_poses(small_run.out_dir / "poses")
    frac = mobile_fraction(rec)
    assert 0.1 < frac["mean"] <= 0.55
    assert frac["max"] > 0.5  # busy moments exist


def test_stats_read_csv_and_parquet_alike(tmp_path):
    from pincode.sim import SimConfig, simulate

    pq_run = simulate(SimConfig(robots=1, days=1, seed=2, workers=1), tmp_path / "pq")
    csv_run = simulate(SimConfig(robots=1, days=1, seed=2, workers=1, format="csv"), tmp_path / "csv")
    a, b = load_poses(pq_run.out_dir / "poses"), load_poses(csv_run.out_dir / "poses")
    assert len(a["t"]) == len(b["t"]) > 80000
    assert abs(a["t"] - b["t"]).max() < 1e-5 and abs(a["x"] - b["x"]).max() < 1e-9
