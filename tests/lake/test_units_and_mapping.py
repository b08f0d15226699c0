"""Bring your own logs (issue 29): a column mapping (profile ``[ingest] columns``, ``pincode ingest --map``)
and the per-file unit checks (``pincode/lake/units.py``), through real ingests into an embedded DuckDB lake."""

from __future__ import annotations

import json
import logging
import math

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from pincode.cli.ingest import command as ingest_command
from pincode.core.config import load_section
from pincode.core.errors import ConfigError
from pincode.lake.catalog import open_catalog
from pincode.lake.columns import MissingColumns, parse_map_option, resolve
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake
from tests.lake.helpers import write

SITE_NAMES = {"robot_id": "RobotName", "ts": "Timestamp", "x": "PosX", "y": "PosY", "theta": "Heading"}
"""How a site's exports name the pose-log columns in these tests."""


def fleet(day: str, robots: int = 3, seconds: int = 60) -> pd.DataFrame:
    """``robots`` robots driving circles for ``seconds`` at 1 Hz from ``day`` 08:00 UTC: 0.5 m/s,
    turning at 0.3 rad/s (17 deg/s), headings wrapped to (-pi, pi] [m, rad, UTC]."""
    t = np.arange(seconds, dtype=float)
    rows = []
    for k in range(robots):
        theta = k + 0.3 * t
        frame = pd.DataFrame(
            {
                "robot_id": f"r{k}",
                "ts": pd.Timestamp(f"{day}T08:00:00Z") + pd.to_timedelta(t, unit="s"),
                "x": 10.0 * k + np.cumsum(0.5 * np.cos(theta)),
                "y": 5.0 + np.cumsum(0.5 * np.sin(theta)),
                "theta": np.angle(np.exp(1j * theta)),
            }
        )
        rows.append(frame)
    out = pd.concat(rows, ignore_index=True)
    out["ts"] = out["ts"].astype("datetime64[us, UTC]")
    return out


def _site_export(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` under the site's column names, with an extra column the mapping does not use."""
    out = frame.rename(columns=SITE_NAMES)
    out["Battery"] = 0.9
    return out


def _file_rules(lake) -> dict[str, tuple[str, str]]:
    """File name -> (rule, detail) of every file rejected whole, from the lake's quarantine view."""
    con = open_lake(lake)
    try:
        rows = con.sql("select source_file, rule, detail from quarantine where file_row is null").fetchall()
    finally:
        con.close()
    return {path.rsplit("/", 1)[-1]: (rule, detail) for path, rule, detail in rows}


def _kept(lake) -> dict[str, int]:
    """Source file name -> rows kept in ``poses``."""
    con = open_lake(lake)
    try:
        rows = con.sql("select source_file, count(*) from poses group by source_file").fetchall()
    finally:
        con.close()
    return {path.rsplit("/", 1)[-1]: n for path, n in rows}


def _catalog_row(lake, name: str) -> tuple:
    con = open_catalog(lake)
    try:
        return con.execute("select status, reason, warnings from files where path like ?", [f"%/{name}"]).fetchall()[0]
    finally:
        con.close()


def test_site_names_through_the_mapping_and_degrees_refused_by_name(tmp_path, config, caplog):
    """A CSV export with the site's own column names is read through ``[ingest] columns``; its twin with
    headings in degrees is rejected whole under ``file_theta_not_radians``, the radians one is kept."""
    src = tmp_path / "exports"
    good = _site_export(fleet("2025-03-01"))
    good["Timestamp"] = good["Timestamp"].map(lambda t: t.isoformat())
    degrees = _site_export(fleet("2025-03-02"))
    degrees["Heading"] = np.degrees(degrees["Heading"])
    write(good, src / "fleet_2025-03-01.csv")
    write(degrees, src / "fleet_2025-03-02.csv.gz")
    mapped = IngestConfig(columns=SITE_NAMES, quarantine_error_fraction=1.0, file_error_fraction=1.0)
    with caplog.at_level(logging.WARNING, "pincode.lake"):
        summary = ingest(src, tmp_path / "lake", mapped)
    assert _kept(tmp_path / "lake") == {"fleet_2025-03-01.csv": 180}
    rule, detail = _file_rules(tmp_path / "lake")["fleet_2025-03-02.csv.gz"]
    assert rule == "file_theta_not_radians"
    assert "headings have |theta| > 2 pi + 0.1 rad" in detail and "degrees" in detail
    assert summary.quarantined_by_rule == {"file_theta_not_radians": 1}
    assert "fleet_2025-03-02.csv.gz: quarantined whole file: file_theta_not_radians" in caplog.text
    assert "ignoring extra column(s) Battery" in caplog.text
    status, reason, _ = _catalog_row(tmp_path / "lake", "fleet_2025-03-02.csv.gz")
    assert status == "quarantined" and reason.startswith("file_theta_not_radians: theta:")
    con = open_lake(tmp_path / "lake")
    try:
        ids, thetas = zip(*con.sql("select robot_id, theta from poses").fetchall())
    finally:
        con.close()
    assert set(ids) == {"r0", "r1", "r2"} and max(abs(t) for t in thetas) <= math.pi


def test_millimetres_and_milliseconds_refused_and_a_good_file_kept(tmp_path, config):
    src = tmp_path / "src"
    write(fleet("2025-03-01"), src / "poses_2025-03-01.parquet")
    mm = fleet("2025-03-02")
    mm[["x", "y"]] *= 1000.0
    write(mm, src / "poses_2025-03-02.parquet")
    ms = fleet("2025-03-03")
    ms["ts"] = ms["ts"].astype("int64") // 1000  # epoch milliseconds, as a number column
    write(ms, src / "poses_2025-03-03.csv")
    summary = ingest(src, tmp_path / "lake", config)
    rules = _file_rules(tmp_path / "lake")
    assert rules["poses_2025-03-02.parquet"][0] == "file_xy_not_metres"
    assert "faster than 10 x max_abs_v_mps = 30 m/s" in rules["poses_2025-03-02.parquet"][1]
    assert rules["poses_2025-03-03.csv"][0] == "file_ts_not_seconds"
    assert "epoch milliseconds" in rules["poses_2025-03-03.csv"][1]
    assert _kept(tmp_path / "lake") == {"poses_2025-03-01.parquet": 180}
    assert summary.files_quarantined == 2 and summary.rows_quarantined == 0  # no row of theirs counted
    assert summary.quarantined_by_rule == {"file_ts_not_seconds": 1, "file_xy_not_metres": 1}


def test_unwrapped_radians_kept_with_a_warning(tmp_path, config):
    frame = fleet("2025-03-01")
    frame["theta"] = frame.groupby("robot_id")["theta"].transform(lambda s: np.unwrap(s.to_numpy())) + 40.0
    write(frame, tmp_path / "src" / "poses_2025-03-01.parquet")
    summary = ingest(tmp_path / "src", tmp_path / "lake", config)
    assert summary.rows_kept == 180 and summary.files_quarantined == 0
    assert any("read as unwrapped radians" in w for w in summary.warnings)
    assert "read as unwrapped radians" in _catalog_row(tmp_path / "lake", "poses_2025-03-01.parquet")[2]


def test_unit_checks_can_be_turned_off(tmp_path):
    frame = fleet("2025-03-01")
    frame["theta"] = np.degrees(frame["theta"])
    write(frame, tmp_path / "src" / "poses_2025-03-01.parquet")
    summary = ingest(tmp_path / "src", tmp_path / "lake", IngestConfig(unit_checks=False))
    assert summary.rows_kept == 180 and summary.files_quarantined == 0  # wrapped as if radians


def test_a_mapped_column_the_file_lacks_names_the_file_and_the_column(tmp_path, config):
    src = tmp_path / "src"
    write(_site_export(fleet("2025-03-01")), src / "fleet_2025-03-01.parquet")
    write(_site_export(fleet("2025-03-02")).drop(columns="Heading"), src / "fleet_2025-03-02.parquet")
    summary = ingest(src, tmp_path / "lake", IngestConfig(columns=SITE_NAMES, file_error_fraction=1.0))
    rule, detail = _file_rules(tmp_path / "lake")["fleet_2025-03-02.parquet"]
    assert rule == "file_missing_columns"
    assert detail.startswith("fleet_2025-03-02.parquet: the column mapping theta = 'Heading' names a column")
    assert "its columns are RobotName, Timestamp, PosX, PosY, Battery" in detail
    assert summary.rows_kept == 180


def test_cli_map_over_a_profile_that_extends_production(tmp_path):
    """The README's worked example: a site profile extending ``production`` maps some names, ``--map`` the rest."""
    profile = tmp_path / "site.toml"
    profile.write_text(
        'extends = "production"\n\n[ingest]\ncolumns = { robot_id = "RobotName", ts = "Timestamp" }\n'
        "file_error_fraction = 1.0\n"
    )
    config = load_section(profile, "ingest", IngestConfig, columns={"x": "PosX"})
    assert config.columns == {"robot_id": "RobotName", "ts": "Timestamp", "x": "PosX"}
    assert config.chunk_rows == load_section("production", "ingest", IngestConfig).chunk_rows  # inherited
    src = tmp_path / "exports"
    write(_site_export(fleet("2025-03-01")), src / "fleet_2025-03-01.parquet")
    mm = _site_export(fleet("2025-03-02"))
    mm[["PosX", "PosY"]] *= 1000.0
    write(mm, src / "fleet_2025-03-02.parquet")
    lake = tmp_path / "lake"
    argv = [str(src), "--lake", str(lake), "--profile", str(profile), "--map", "x=PosX, y=PosY,theta=Heading"]
    result = CliRunner().invoke(ingest_command, [*argv, "--json", "-", "--quiet"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["rows_kept"] == 180 and summary["quarantined_by_rule"] == {"file_xy_not_metres": 1}
    assert _file_rules(lake)["fleet_2025-03-02.parquet"][0] == "file_xy_not_metres"
    bad = CliRunner().invoke(ingest_command, [str(src), "--lake", str(lake), "--map", "heading=Heading"])
    assert bad.exit_code != 0 and "'heading' is not a pose-log column" in str(bad.exception)


def test_mapping_rules():
    assert parse_map_option("robot_id=RobotName, ts = Timestamp,") == {"robot_id": "RobotName", "ts": "Timestamp"}
    for text, message in (
        ("robot_id", "expected canonical=SourceColumn"),
        ("x=A,y=A", "mapped to more than one name"),
        ("speed=V", "'speed' is not a pose-log column"),
    ):
        with pytest.raises(ValueError, match=message):
            parse_map_option(text)
    with pytest.raises(ConfigError, match="'Theta' is not a pose-log column"):
        IngestConfig(columns={"Theta": "heading"})
    swapped = resolve(["robot_id", "ts", "x", "y", "theta"], {"x": "y", "y": "x"}, "f.csv")
    assert swapped.canonical == ("robot_id", "ts", "x", "y", "theta")
    assert swapped.source == ("robot_id", "ts", "y", "x", "theta")
    with pytest.raises(MissingColumns, match=r"f.csv: missing required column\(s\) ts"):
        resolve(["robot_id", "ts", "x", "y", "theta"], {"x": "ts"}, "f.csv")  # ts is x's source now


def _load_examples_script():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "docs" / "examples" / "make_examples.py"
    spec = importlib.util.spec_from_file_location("make_examples", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, path.parent


def test_the_documented_examples_are_current_and_ingest_to_the_same_rows(tmp_path, config):
    """docs/examples/poses.{csv,csv.gz,parquet} are what make_examples.py writes, and each is ten kept rows."""
    import pyarrow.parquet as pq

    script, folder = _load_examples_script()
    fresh = script.write_examples(tmp_path / "fresh")
    for path in fresh[:2]:
        assert path.read_bytes() == (folder / path.name).read_bytes(), f"docs/examples/{path.name} is stale"
    assert pq.read_table(fresh[2]).equals(pq.read_table(folder / "poses.parquet"))
    contents = []
    for name in ("poses.csv", "poses.csv.gz", "poses.parquet"):
        summary = ingest(folder / name, tmp_path / name, config)
        assert (summary.rows_in, summary.rows_kept, summary.files_quarantined, summary.warnings) == (10, 10, 0, ())
        con = open_lake(tmp_path / name)
        try:
            contents.append(
                con.sql("select robot_id, ts, x, y, theta, v, omega from poses order by robot_id, ts").fetchall()
            )
        finally:
            con.close()
    assert contents[0] == contents[1] == contents[2]
    assert [row[5:] for row in contents[0] if row[0] == "amr-02"][2] == (None, None)  # empty v, omega: null


def test_readme_bring_your_own_logs_profile_loads_and_its_flow_parameters_exist(tmp_path):
    """The README's profile is a valid profile extending production; its ``-p`` names are parameters of the flow."""
    import ast
    import re
    from pathlib import Path

    from pincode.settings import Settings

    root = Path(__file__).resolve().parents[2]
    readme = (root / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Bring your own logs", 1)[1].split("\n## ", 1)[0]
    toml = section.split("```toml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "mysite.toml").write_text(toml)
    settings = Settings.load(tmp_path / "mysite.toml")
    assert settings.ingest.columns == SITE_NAMES and settings.gates == Settings.load("production").gates
    tree = ast.parse((root / "flows" / "monthly_retrain.py").read_text(encoding="utf-8"))
    flow = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "monthly_retrain")
    parameters = {a.arg for a in flow.args.args}
    used = set(re.findall(r"-p (\w+)=", section))
    assert used == {"source", "month", "profile"} and used <= parameters
