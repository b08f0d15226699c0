"""The operator's forecast: start records a few hundred ms apart, and ``pincode forecast --lake LAKE --at T``.

The lake is built by the real ingest and resampler from pose logs with exact solutions: a robot on a
straight line at 1 m/s, one on a circle, one that stops logging after a minute and one that starts
after three. Every CLI call goes through ``pincode.cli.main``, the entry point the shell runs.
"""

from __future__ import annotations

import datetime as dt
import json
import shlex
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch

from pincode.cli import main
from pincode.core.errors import PincodeError
from pincode.data.config import DatasetConfig
from pincode.data.resample import resample_lake
from pincode.forecast.service import Forecaster
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.model.artifact import save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE

STATS = {"x_mean": 20.0, "y_mean": 10.0, "pos_std": 8.0, "v_std": 0.5, "omega_std": 0.3}
DAY = "2026-01-05"
T0 = dt.datetime(2026, 1, 5, 8, tzinfo=dt.timezone.utc).timestamp()  # the logs start at 08:00:00 UTC
START = pd.Timestamp("2026-01-05 08:00:00", tz="UTC")


def _line(t):
    """The straight-line robot: x = 2 + (t - T0) [m], y = 3, theta = 0, v = 1 m/s, omega = 0."""
    s = np.asarray(t, dtype=np.float64) - T0
    return 2.0 + s, np.full_like(s, 3.0), np.zeros_like(s), np.ones_like(s), np.zeros_like(s)


def _circle(t, centre=(10.0, 10.0), radius=8.0, omega=0.1):
    """A robot on a circle at constant v = radius * omega, counter-clockwise from the bottom."""
    s = np.asarray(t, dtype=np.float64) - T0
    phase = omega * s
    return (
        centre[0] + radius * np.sin(phase),
        centre[1] - radius * np.cos(phase),
        np.angle(np.exp(1j * phase)),
        np.full_like(s, radius * omega),
        np.full_like(s, omega),
    )


def _write_logs(folder, robots: dict):
    """``folder/poses_DAY.parquet`` from ``{robot_id: (record times [epoch s], motion(t) -> x, y, theta, v,
    omega)}``."""
    folder.mkdir(parents=True, exist_ok=True)
    cols = {k: [] for k in ("robot_id", "ts", "x", "y", "theta", "v", "omega")}
    for robot, (t, motion) in robots.items():
        cols["robot_id"] += [robot] * len(t)
        cols["ts"].append(np.round(np.asarray(t) * 1e6).astype(np.int64))
        for name, values in zip(("x", "y", "theta", "v", "omega"), motion(t)):
            cols[name].append(values)
    pq.write_table(
        pa.table(
            {
                "robot_id": cols["robot_id"],
                "ts": pa.array(np.concatenate(cols["ts"]), type=pa.timestamp("us", tz="UTC")),
                **{k: np.concatenate(cols[k]) for k in ("x", "y", "theta", "v", "omega")},
            }
        ),
        folder / f"poses_{DAY}.parquet",
    )


def _build_lake(root, robots: dict):
    _write_logs(root / "src", robots)
    ingest(root / "src", root / "lake", IngestConfig())
    resample_lake(root / "lake", DatasetConfig())
    return root / "lake"


@pytest.fixture(scope="module")
def lake(tmp_path_factory):
    """Five minutes from 08:00 at about 1 Hz, each robot at its own phase with jitter."""
    rng = np.random.default_rng(0)
    jitter = lambda n: rng.uniform(0.0, 0.2, n)  # noqa: E731
    n = 300
    return _build_lake(
        tmp_path_factory.mktemp("lake"),
        {
            "line": (T0 + np.arange(n) + 0.3 + jitter(n), _line),
            "arc": (T0 + np.arange(n) + 0.6 + jitter(n), _circle),
            "late": (
                T0 + np.arange(60) + 0.1 + jitter(60),
                lambda t: _circle(t, centre=(20.0, 5.0), radius=2.0, omega=0.0),
            ),
            "far": (T0 + 180 + np.arange(120) + 0.2, lambda t: _circle(t, centre=(30.0, 5.0), radius=2.0, omega=0.0)),
        },
    )


@pytest.fixture(scope="module")
def model_folder(tmp_path_factory):
    torch.manual_seed(0)
    config = ModelConfig(
        layout="per_robot",
        n_robots=4,
        latent_per_robot=3,
        ae_hidden=8,
        ae_layers=2,
        field_hidden=8,
        field_hidden_layers=1,
    )
    return save_artifact(PINCoDE(config, STATS), tmp_path_factory.mktemp("model") / "model")


def _cli(capsys, *args, inputs: str | None = "logged") -> tuple[int, str, str]:
    """``pincode forecast ARGS`` in this process: (exit status, stdout, stderr). These tests back-test the
    logged-controls path (``--inputs logged``) unless ``inputs`` says otherwise (None: the command's default)."""
    extra = [] if inputs is None or "--inputs" in map(str, args) else ["--inputs", inputs]
    try:
        main(["forecast", *map(str, args), *extra])  # --threads 1, the default: a shared machine
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


# --- per-robot start records within a tolerance ------------------------------------------------


def _records_300ms_apart():
    """Three robots' latest records 0, 300 and 600 ms after 08:00, with their odometry."""
    ts = START + pd.to_timedelta([0.0, 0.3, 0.6], unit="s")
    return pd.DataFrame(
        {
            "robot_id": ["a", "b", "c"],
            "ts": ts,
            "x": [0.0, 5.0, 10.0],
            "y": [0.0, 5.0, 0.0],
            "theta": [0.0, np.pi / 2, 0.5],
            "v": [1.0, 0.5, 0.8],
            "omega": [0.0, 0.0, 0.4],
        }
    )


def _controls(robots, horizon):
    return pd.DataFrame(
        {
            "robot_id": np.repeat(robots, horizon + 1),
            "step": np.tile(np.arange(horizon + 1), len(robots)),
            "v": 0.7,
            "omega": 0.05,
        }
    )


def test_start_records_300_ms_apart_are_brought_to_the_newest_on_their_odometry(model_folder):
    forecaster = Forecaster.load(model_folder)
    records = _records_300ms_apart()
    got = forecaster.predict(records, controls=_controls(["a", "b", "c"], 6), horizon_s=6)
    start = START + pd.Timedelta(seconds=0.6)
    assert got["ts"].iloc[0] == start and got["ts"].iloc[-1] == start + pd.Timedelta(seconds=6)
    # by hand: a drives 0.6 s along x, b 0.3 s along y, c is already at the start
    at_start = pd.DataFrame(
        {
            "robot_id": ["a", "b", "c"],
            "ts": start,
            "x": [0.6, 5.0, 10.0],
            "y": [0.0, 5.15, 0.0],
            "theta": [0.0, np.pi / 2, 0.5],
        }
    )
    expected = forecaster.predict(at_start, controls=_controls(["a", "b", "c"], 6), horizon_s=6)
    np.testing.assert_allclose(got[["x", "y", "theta"]].to_numpy(), expected[["x", "y", "theta"]].to_numpy(), atol=1e-5)


def _arc(x, y, theta, v, omega, dt_s):
    """By hand: the pose after ``dt_s`` on a circle of radius ``v / omega``."""
    return (
        x + v / omega * (np.sin(theta + omega * dt_s) - np.sin(theta)),
        y - v / omega * (np.cos(theta + omega * dt_s) - np.cos(theta)),
        theta + omega * dt_s,
    )


def test_a_turning_robot_moves_on_its_arc_and_one_without_odometry_on_the_controls(model_folder):
    forecaster = Forecaster.load(model_folder)
    records = _records_300ms_apart()
    records["ts"] = START + pd.to_timedelta([0.0, 0.3, -0.5], unit="s")  # b is the newest; c 0.8 s before it
    start = START + pd.Timedelta(seconds=0.3)
    controls = _controls(["a", "b", "c"], 4)  # step 0: v = 0.7 m/s, omega = 0.05 rad/s
    c = _arc(10.0, 0.0, 0.5, 0.8, 0.4, 0.8)
    at_start = pd.DataFrame(
        {
            "robot_id": ["a", "b", "c"],
            "ts": start,
            "x": [0.3, 5.0, c[0]],
            "y": [0.0, 5.0, c[1]],
            "theta": [0.0, np.pi / 2, c[2]],
        }
    )
    got = forecaster.predict(records, controls=controls, horizon_s=4)
    expected = forecaster.predict(at_start, controls=controls, horizon_s=4)
    np.testing.assert_allclose(got[["x", "y", "theta"]].to_numpy(), expected[["x", "y", "theta"]].to_numpy(), atol=1e-5)
    moved = [_arc(0.0, 0.0, 0.0, 0.7, 0.05, 0.3), (5.0, 5.0, np.pi / 2), _arc(10.0, 0.0, 0.5, 0.7, 0.05, 0.8)]
    on_controls = pd.DataFrame(
        {
            "robot_id": ["a", "b", "c"],
            "ts": start,
            "x": [m[0] for m in moved],
            "y": [m[1] for m in moved],
            "theta": [m[2] for m in moved],
        }
    )
    got = forecaster.predict(records.drop(columns=["v", "omega"]), controls=controls, horizon_s=4)
    expected = forecaster.predict(on_controls, controls=controls, horizon_s=4)
    np.testing.assert_allclose(got[["x", "y", "theta"]].to_numpy(), expected[["x", "y", "theta"]].to_numpy(), atol=1e-5)


def test_a_record_beyond_the_tolerance_is_refused_naming_the_robot_and_its_offset(model_folder):
    forecaster = Forecaster.load(model_folder)
    records = _records_300ms_apart()
    records.loc[1, "ts"] = START - pd.Timedelta(seconds=1.2)  # 1.8 s before the newest record (c)
    with pytest.raises(PincodeError, match=r"robot\(s\) logged too far .*'b' \(-1\.80 s\); the start tolerance is 1 s"):
        forecaster.predict(records, controls=_controls(["a", "b", "c"], 4), horizon_s=4)
    out = forecaster.predict(records, controls=_controls(["a", "b", "c"], 4), horizon_s=4, start_tolerance_s=2.0)
    assert out["robot_id"].nunique() == 3


def test_the_cli_accepts_latest_records_and_a_start_tolerance(tmp_path, capsys, model_folder):
    records = _records_300ms_apart()
    records.loc[1, "ts"] = START - pd.Timedelta(seconds=1.2)
    records.to_parquet(tmp_path / "latest.parquet")
    _controls(["a", "b", "c"], 5).to_csv(tmp_path / "controls.csv", index=False)
    args = (
        "--model",
        model_folder,
        "--initial",
        tmp_path / "latest.parquet",
        "--controls",
        tmp_path / "controls.csv",
        "--horizon",
        5,
        "--out",
        tmp_path / "f.csv",
    )
    code, _, err = _cli(capsys, *args)
    assert code == 2 and "'b' (-1.80 s)" in err and "--start-tolerance" in err
    code, out, err = _cli(capsys, *args, "--start-tolerance", 2)
    assert code == 0, err
    assert "start 2026-01-05T08:00:00.600Z; 2 of 3 robots brought to it (at most 1.80 s; 2 on odometry)" in err
    assert len(pd.read_csv(tmp_path / "f.csv")) == 3 * 6


def test_the_serving_door_takes_latest_records_as_iso_text_of_mixed_precision(model_folder):
    forecaster = Forecaster.load(model_folder)
    records = _records_300ms_apart().drop(columns=["v", "omega"])
    records["ts"] = ["2026-01-05T08:00:00Z", "2026-01-05T08:00:00.3Z", "2026-01-05T08:00:00.600Z"]
    frame = pd.concat(
        [records.assign(table="initial"), _controls(["a", "b", "c"], 3).assign(table="controls")], ignore_index=True
    )
    out = forecaster.predict_frame(frame)
    assert out["ts"].iloc[0] == "2026-01-05T08:00:00.600Z" and out["ts"].iloc[-1] == "2026-01-05T08:00:03.600Z"


# --- pincode forecast --lake LAKE --at T --------------------------------------------------------


def test_backtest_scores_against_the_logged_poses_as_by_hand(tmp_path, capsys, lake, model_folder):
    out, png, doc = tmp_path / "f.csv", tmp_path / "f.png", tmp_path / "f.json"
    code, stdout, err = _cli(
        capsys,
        "--model",
        model_folder,
        "--lake",
        lake,
        "--at",
        "2026-01-05T08:00:30Z",
        "--robots",
        "line",
        "--out",
        out,
        "--plot",
        png,
        "--json",
        doc,
    )
    assert code == 0, err
    assert "1 robots at 2026-01-05T08:00:30Z (1 from poses_1hz" in err and "back-test against what" in stdout
    forecast = pd.read_csv(out)
    assert list(forecast.columns) == ["robot_id", "step", "ts", "x", "y", "theta"] and len(forecast) == 61
    assert forecast["ts"].iloc[-1].startswith("2026-01-05 08:01:30")
    # by hand: the straight-line robot was at x = 2 + 30 + k, y = 3 at second k of the horizon
    k = forecast["step"].to_numpy()
    x, y, *_ = _line(T0 + 30 + k)
    error = np.hypot(forecast["x"].to_numpy() - x, forecast["y"].to_numpy() - y)
    scores = json.loads(doc.read_text())["backtest"]
    assert scores["horizons_s"] == [5, 10, 60] and scores["robots"] == 1
    for h in (5, 10, 60):
        assert scores["models"]["pincode"]["ade_m"][str(h)] == pytest.approx(error[1 : h + 1].mean(), abs=1e-4)
        assert scores["models"]["pincode"]["fde_m"][str(h)] == pytest.approx(error[h], abs=1e-4)
        assert scores["models"]["unicycle"]["ade_m"][str(h)] < 1e-4  # logged controls of a straight line: exact
    assert scores["models"]["pincode"]["ade_m"]["60"] > 0.1  # an untrained model: the scores are its own
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_default_floor_is_every_robot_the_lake_can_answer_for(tmp_path, capsys, lake, model_folder):
    code, stdout, err = _cli(
        capsys,
        "--model",
        model_folder,
        "--lake",
        lake,
        "--at",
        "2026-01-05T08:00:30Z",
        "--out",
        tmp_path / "f.parquet",
        "--json",
        tmp_path / "f.json",
    )
    assert code == 0, err
    doc = json.loads((tmp_path / "f.json").read_text())
    assert doc["robots"] == ["arc", "line"] and doc["controls"] == "logged"
    assert "have no record within 1 s of the start, not forecast: far" in err
    assert "left out (logged series shorter than the horizon): 'late' (logged to +29 s)" in err
    assert doc["backtest"]["models"]["unicycle"]["ade_m"]["60"] < 1e-3  # the circle, resampled from jittered records
    assert set(pd.read_parquet(tmp_path / "f.parquet")["robot_id"]) == {"arc", "line"}


def test_a_time_outside_the_lake_names_its_range(tmp_path, capsys, lake, model_folder):
    code, _, err = _cli(
        capsys, "--model", model_folder, "--lake", lake, "--at", "2026-01-05T09:00:00Z", "--out", tmp_path / "f.csv"
    )
    assert code == 2
    assert "--at 2026-01-05T09:00:00Z is outside the lake" in err
    assert "its poses run from 2026-01-05T08:00:00.1" in err and "to 2026-01-05T08:04:59." in err


def test_a_robot_with_no_record_near_the_time_is_named(tmp_path, capsys, lake, model_folder):
    code, _, err = _cli(
        capsys,
        "--model",
        model_folder,
        "--lake",
        lake,
        "--at",
        "2026-01-05T08:00:30Z",
        "--robots",
        "line,far",
        "--robots",
        "ghost",
        "--out",
        tmp_path / "f.csv",
    )
    assert code == 2
    assert "no pose record within 1 s of 2026-01-05T08:00:30Z" in err
    assert "'far' (nearest +150.20 s away)" in err and "'ghost' (none within 60 min)" in err and "'line'" not in err


def test_logged_controls_that_do_not_cover_the_horizon_are_a_clear_error(tmp_path, capsys, lake, model_folder):
    base = ("--model", model_folder, "--lake", lake, "--out", tmp_path / "f.csv")
    code, _, err = _cli(capsys, *base, "--at", "2026-01-05T08:00:30Z", "--robots", "line,late")
    assert code == 2
    assert "do not cover the 60 s horizon from 2026-01-05T08:00:30Z for 1 robot(s): 'late' (logged to +29 s)" in err
    assert "give --controls or --waypoints" in err
    code, _, err = _cli(capsys, *base, "--at", "2026-01-05T08:04:30Z")  # the lake ends 30 s later
    assert code == 2 and "for 3 robot(s)" in err and "give --controls" in err
    # given controls forecast the same floor; a back-test asked for is refused, an automatic one scores the
    # robots the lake covers only, and says so
    _controls(["line", "late"], 40).to_csv(tmp_path / "c.csv", index=False)
    given = (*base, "--at", "2026-01-05T08:00:30Z", "--controls", tmp_path / "c.csv", "--horizon", 40)
    code, _, err = _cli(capsys, *given, "--backtest")
    assert code == 2 and "cannot back-test" in err and "'late' (logged to +29 s)" in err
    code, stdout, err = _cli(capsys, *given)
    assert code == 0, err
    assert "note: back-test of the 1 robot(s) the lake covers only" in err and "'late' (logged to +29 s)" in err
    assert "back-test against what" in stdout and "(1 robots, given controls)" in stdout
    assert set(pd.read_csv(tmp_path / "f.csv")["robot_id"]) == {"line", "late"}


def test_off_the_second_grid_the_nearest_records_are_brought_to_the_time(tmp_path, capsys, lake, model_folder):
    _controls(["line"], 10).to_csv(tmp_path / "c.csv", index=False)
    at = "2026-01-05T08:00:30.250Z"
    code, _, err = _cli(
        capsys,
        "--model",
        model_folder,
        "--lake",
        lake,
        "--at",
        at,
        "--controls",
        tmp_path / "c.csv",
        "--horizon",
        10,
        "--out",
        tmp_path / "f.csv",
    )
    assert code == 0, err
    assert "1 from their nearest raw record" in err and "note: no back-test: --at is not on a whole second" in err
    # the straight line moved on its own odometry to 08:00:30.25 is where it was then: as from an exact record
    x, y, theta, *_ = _line([T0 + 30.25])
    exact = pd.DataFrame({"robot_id": ["line"], "ts": [pd.Timestamp(at)], "x": x, "y": y, "theta": theta})
    expected = Forecaster.load(model_folder).predict(exact, controls=_controls(["line"], 10), horizon_s=10)
    np.testing.assert_allclose(
        pd.read_csv(tmp_path / "f.csv")[["x", "y", "theta"]].to_numpy(),
        expected[["x", "y", "theta"]].to_numpy(),
        atol=1e-5,
    )
    code, _, err = _cli(capsys, "--model", model_folder, "--lake", lake, "--at", at, "--out", tmp_path / "f.csv")
    assert code == 2 and "not on a whole second" in err and "--controls / --waypoints" in err


def test_a_100_robot_floor_answers_and_backtests(tmp_path_factory, capsys, model_folder):
    """Benchmark-style: prints the wall time of the whole command for 100 robots (no assertion on time)."""
    rng = np.random.default_rng(1)
    n = 240
    robots = {}
    for r in range(100):
        centre, radius, omega = (8.0 * (r % 10), 6.0 * (r // 10)), 2.0 + 0.02 * r, 0.05 + 0.001 * r
        robots[f"r{r:03d}"] = (
            T0 + np.arange(n) + rng.uniform(0, 0.9) + rng.uniform(0, 0.1, n),
            lambda t, c=centre, rad=radius, om=omega: _circle(t, c, rad, om),
        )
    root = tmp_path_factory.mktemp("lake100")
    lake100 = _build_lake(root, robots)
    started = time.perf_counter()
    code, stdout, err = _cli(
        capsys,
        "--model",
        model_folder,
        "--lake",
        lake100,
        "--at",
        "2026-01-05T08:02:00Z",
        "--out",
        root / "f.parquet",
        "--json",
        root / "f.json",
    )
    seconds = time.perf_counter() - started
    assert code == 0, err
    doc = json.loads((root / "f.json").read_text())
    assert len(doc["robots"]) == 100 and doc["backtest"]["robots"] == 100
    assert doc["backtest"]["models"]["unicycle"]["ade_m"]["60"] < 1e-2
    with capsys.disabled():
        print(
            f"\n[bench] pincode forecast --lake --at: 100 robots x 60 s with back-test in {seconds:.2f} s "
            f"(model {doc['model_seconds']:.3f} s; tiny untrained per_robot model)"
        )


def test_the_readme_lake_command_runs(tmp_path, capsys, lake, model_folder):
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Forecasting a floor", 1)[1].split("\n## ", 1)[0]
    text = section.replace("\\\n", " ")
    command = next(line for line in text.splitlines() if line.startswith("pincode forecast") and "--lake" in line)
    argv = shlex.split(command.split("#", 1)[0])[2:]
    swap = {
        "--model": model_folder,
        "--lake": lake,
        "--at": "2026-01-05T08:00:30Z",
        "--out": tmp_path / "f.parquet",
        "--plot": tmp_path / "f.png",
        "--json": tmp_path / "f.json",
    }
    for option, value in swap.items():
        argv[argv.index(option) + 1] = str(value)
    code, stdout, err = _cli(capsys, *argv, inputs=None)
    assert code == 0, (command, err)
    assert "back-test against" in stdout and (tmp_path / "f.json").is_file() and (tmp_path / "f.png").is_file()


def test_a_lake_not_yet_resampled_is_named_and_dataset_resample_makes_it_answer(tmp_path, capsys, model_folder):
    """The operator's path on a fresh lake of one day (too few days for a dataset): ingest, forecast
    (refused, naming the command), `pincode dataset resample`, forecast with its back-test."""
    root = tmp_path
    _write_logs(root / "src", {"line": (T0 + np.arange(200) + 0.4, _line), "arc": (T0 + np.arange(200) + 0.7, _circle)})
    ingest(root / "src", root / "lake", IngestConfig())
    base = ("--model", model_folder, "--lake", root / "lake", "--at", "2026-01-05T08:01:00Z", "--out", root / "f.csv")
    code, _, err = _cli(capsys, *base)
    assert code == 2 and "the lake has no poses_1hz at 2026-01-05T08:01:00Z" in err
    assert "`pincode dataset resample --lake LAKE` writes it" in err
    try:
        main(["dataset", "resample", "--lake", str(root / "lake"), "--quiet", "--json", str(root / "r.json")])
    except SystemExit as exc:
        assert not exc.code
    said = capsys.readouterr().out
    summary = json.loads((root / "r.json").read_text())
    assert summary["days_written"] == 1 and summary["robots"] == 2 and summary["output_rows"] > 2 * 190
    assert f"resampled {root / 'lake'}/poses_1hz: 1 day(s) written, 0 unchanged; 2 robots" in said
    code, stdout, err = _cli(capsys, *base)
    assert code == 0, err
    assert "back-test against" in stdout and set(pd.read_csv(root / "f.csv")["robot_id"]) == {"line", "arc"}


def test_the_live_default_reads_only_the_past_and_at_latest_is_the_newest_record(tmp_path, capsys, lake, model_folder):
    """Without --inputs the forecast is a live one: newest records at or before --at, the plans known then
    (this lake has none: every robot stands still, coverage 0 %, said so); --at latest is the newest record."""
    args = ("--model", model_folder, "--lake", lake, "--out", tmp_path / "f.csv", "--json", tmp_path / "f.json")
    code, stdout, err = _cli(capsys, *args, "--at", "2026-01-05T08:00:30Z", inputs=None)
    assert code == 0, err
    assert "from their newest record at or before it" in err and "the lake has no plans table" in err
    assert "plan coverage of the 60 s horizon:" in stdout and "0 %" in stdout
    doc = json.loads((tmp_path / "f.json").read_text())
    assert doc["controls"] == "known" and set(doc["plan_coverage"].values()) == {0.0}
    # no plans: every robot has no known plan ahead, and the operator is told so
    assert set(doc["plan_situation"]) == set(doc["robots"]) and set(doc["plan_situation"].values()) == {"none"}
    assert f"plan situation over the 60 s: {len(doc['robots'])} no known plan ahead" in stdout
    # no plans: the references are zero after step 0, so the forecast is the unicycle's on them
    out = pd.read_csv(tmp_path / "f.csv")
    assert len(out) == 61 * len(doc["robots"])
    code, stdout, err = _cli(capsys, *args, "--at", "latest", inputs=None)
    assert code == 0, err
    assert "--at latest: the lake's newest record, 2026-01-05T08:0" in err
