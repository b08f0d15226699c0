"""Odometry calibration and the calibrated unicycles, against fleets whose odometry errors are known.

Truth: exact unicycle trajectories (``integrate_unicycle`` on the true controls, linear inside a
step). Logged odometry: ``v_logged = v / a``, ``omega_logged = (omega - c) / b``, so the calibration
must find ``(a, b, c)`` for each robot. The dataset tests write those robots into a raw lake and
build a real dataset from it (``build_dataset``: resampling, window selection, index.parquet).
"""

from __future__ import annotations

import datetime as dt
import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch

from pincode.baselines.calibrated_unicycle import CalibratedUnicycleForecaster
from pincode.baselines.registry import ANALYTIC, analytic_baseline, parse_baselines
from pincode.baselines.unicycle import UnicycleForecaster
from pincode.core.errors import ConfigError, DataError
from pincode.core.unicycle import integrate_unicycle
from pincode.data import calibration as calibration_module
from pincode.data.build import build_dataset
from pincode.data.calibration import (
    CALIBRATION_FILE,
    IDENTITY,
    FleetCalibration,
    OdometryCalibration,
    fit_calibration,
    fit_steps,
    load_or_fit_calibration,
)
from pincode.data.config import DatasetConfig
from pincode.data.loader import open_dataset

TRUTH = {
    "r0": (1.06, 0.94, 0.004),
    "r1": (1.03, 0.97, 0.002),
    "r2": (1.10, 0.92, 0.003),
    "r3": (1.05, 0.96, 0.001),
    "r4": (1.08, 0.95, -0.0015),
}
"""Per robot ``(a, b, c)``: true = a * logged v, b * logged omega + c [-, -, rad/s]."""
NEWCOMER = "r9"
"""A robot that appears on the validation day only (never seen in training)."""
DAY0 = dt.date(2025, 1, 6)
SECONDS = 2400


def true_controls(g: np.random.Generator, n: int, t: int) -> np.ndarray:
    """``(n, t, 2)`` piecewise-constant true ``v, omega``: straight runs, arcs, in-place turns, stops."""
    u = np.zeros((n, t, 2))
    for i in range(n):
        k = 0
        while k < t:
            m, kind = int(g.integers(4, 15)), int(g.integers(0, 4))
            if kind == 0:
                u[i, k : k + m] = (g.uniform(0.3, 1.4), 0.0)
            elif kind == 1:
                u[i, k : k + m] = (g.uniform(0.3, 1.2), g.uniform(-0.4, 0.4))
            elif kind == 2:
                u[i, k : k + m] = (0.0, g.choice([-1.0, 1.0]) * g.uniform(0.3, 1.2))
            k += m  # kind 3: standing still
    return u


def corrupted_fleet(g: np.random.Generator, n: int, t: int, abc) -> tuple[np.ndarray, np.ndarray]:
    """``n`` exact trajectories ``(n, t, 3)`` and their logged controls ``(n, t, 2)``.

    ``abc``: one ``(a, b, c)`` for all, or ``(n, 3)``, one per trajectory. Trajectory ``i`` starts
    near ``x = 100 i`` m.
    """
    u = true_controls(g, n, t)
    init = np.stack(
        (100.0 * np.arange(n) + g.uniform(0, 50, n), g.uniform(0, 30, n), g.uniform(-math.pi, math.pi, n)), -1
    )
    poses = integrate_unicycle(torch.from_numpy(init)[:, None], torch.from_numpy(u)[:, None], 1.0)[:, 0].numpy()
    a, b, c = (np.broadcast_to(np.asarray(abc, dtype=np.float64), (n, 3))[:, k, None] for k in range(3))
    return poses, np.stack((u[..., 0] / a, (u[..., 1] - c) / b), -1)


def assert_close(cal: OdometryCalibration, abc, tol=(5e-4, 1e-6, 1e-6)):
    a, b, c = abc
    errors = (abs(cal.v_scale - a), abs(cal.omega_scale - b), abs(cal.gyro_bias_radps - c))
    assert all(e < t for e, t in zip(errors, tol)), (cal, abc, errors)


# --- the pure fit --------------------------------------------------------------------------------


def test_fit_steps_recovers_each_robots_scales_and_bias():
    g = np.random.default_rng(0)
    parts = [corrupted_fleet(g, 12, 241, abc) for abc in TRUTH.values()]
    poses, controls = np.concatenate([p for p, _ in parts]), np.concatenate([c for _, c in parts])
    robot = np.repeat(np.arange(len(TRUTH)), 12)
    fit = fit_steps(poses, controls, 1.0, robot, min_steps=600)
    assert sorted(fit.per_robot) == list(range(len(TRUTH)))
    for r, abc in enumerate(TRUTH.values()):
        assert_close(fit.per_robot[r], abc)
    # one shared (a, b, c): the fleet fit is exact too
    poses, controls = corrupted_fleet(g, 30, 241, (1.07, 0.95, 0.003))
    fleet = fit_steps(poses, controls, 1.0, np.zeros(30, int)).fleet
    assert_close(fleet, (1.07, 0.95, 0.003))


def test_localisation_jumps_and_spikes_do_not_move_the_fit():
    g = np.random.default_rng(1)
    poses, controls = corrupted_fleet(g, 30, 241, (1.07, 0.95, 0.003))
    jumped = poses.copy()
    for i in range(30):
        for start in g.integers(0, 230, 2):  # a wrong fix held for 2..15 s (the simulator's: 0.15 m, 0.02 rad)
            hold = slice(start, start + int(g.integers(2, 16)))
            jumped[i, hold, :2] += g.normal(0, 0.5, 2)
            jumped[i, hold, 2] += g.normal(0, 0.05)
        for k in g.integers(1, 240, 3):  # single-sample spikes: metres off, heading flipped
            jumped[i, k, :2] += g.uniform(5, 30) * g.choice([-1, 1], 2)
            jumped[i, k, 2] += math.pi
    jumped[..., 2] = np.pi - np.mod(np.pi - jumped[..., 2], 2 * np.pi)
    fit = fit_steps(jumped, controls, 1.0, np.zeros(30, int))
    assert_close(fit.fleet, (1.07, 0.95, 0.003), tol=(3e-3, 2e-3, 2e-4))
    assert fit.steps < 30 * 240 - 150  # each spike spoils two steps


def test_a_robot_with_too_few_moving_steps_or_no_turns_uses_the_fleet_fit():
    g = np.random.default_rng(2)
    moving, logged = corrupted_fleet(g, 10, 241, (1.05, 0.95, 0.0))
    parked = np.repeat(moving[:2, :1], 241, axis=1)  # robot 1: never moves
    straight = np.zeros((3, 241, 3))  # robot 2: drives straight only
    straight[..., 0] = np.arange(241) * 1.0
    straight_logged = np.zeros((3, 241, 2))
    straight_logged[..., 0] = 1.0 / 1.05
    poses = np.concatenate([moving, parked, straight])
    controls = np.concatenate([logged, np.zeros((2, 241, 2)), straight_logged])
    fit = fit_steps(poses, controls, 1.0, np.array([0] * 10 + [1] * 2 + [2] * 3), min_steps=600)
    assert sorted(fit.per_robot) == [0]
    assert fit.moving_steps[1] == 0 and fit.moving_steps[2] == 720
    with pytest.raises(DataError, match="no usable step"):
        fit_steps(np.full((2, 5, 3), np.nan), np.zeros((2, 5, 2)), 1.0, np.zeros(2, int))


def test_odometry_calibration_applies_to_any_leading_shape():
    cal = OdometryCalibration(1.1, 0.9, 0.01)
    controls = torch.tensor([[[1.0, 0.5], [0.0, -1.0]]])
    assert torch.allclose(cal.apply(controls), torch.tensor([[[1.1, 0.46], [0.0, -0.89]]]))
    assert torch.equal(IDENTITY.apply(controls), controls)
    with pytest.raises(ValueError, match="finite"):
        OdometryCalibration(float("nan"), 1.0, 0.0)


# --- the forecaster ------------------------------------------------------------------------------


def _random_inputs(batch=3, robots=4, steps=31, seed=0):
    g = torch.Generator().manual_seed(seed)
    init = torch.rand(batch, robots, 3, generator=g, dtype=torch.float64) * 10
    controls = torch.rand(batch, robots, steps, 2, generator=g, dtype=torch.float64) - 0.5
    return init, controls


def test_forecast_windows_with_identity_calibrations_is_the_unicycle_exactly():
    init, controls = _random_inputs()
    cal = FleetCalibration(IDENTITY, {"a": IDENTITY, "b": IDENTITY}, steps=1, robots_fitted=2)
    ids = {10: ["a", "b", "c", "d"], 11: ["b", "a", "zz", "c"], 12: ["d", "c", "b", "a"]}
    model = CalibratedUnicycleForecaster(cal, per_robot=True, robot_ids=ids)
    expected = integrate_unicycle(init, controls, 1.0)
    assert torch.equal(model.forecast_windows(init, controls, 1.0, torch.tensor([10, 11, 12])), expected)
    assert torch.equal(model.forecast(init, controls, 1.0), expected)
    assert model.name == "calibrated_unicycle_per_robot"
    assert CalibratedUnicycleForecaster(cal, per_robot=False).name == "calibrated_unicycle"


def test_per_robot_forecast_uses_each_robots_fit_and_the_fleet_fit_for_unknown_robots():
    init, controls = _random_inputs(batch=2, robots=3)
    fleet, own = OdometryCalibration(1.05, 0.95, 0.002), OdometryCalibration(0.9, 1.1, -0.01)
    cal = FleetCalibration(fleet, {"known": own}, steps=100, robots_fitted=1)
    model = CalibratedUnicycleForecaster(
        cal, per_robot=True, robot_ids={0: ["known", "ghost", "known"], 1: ["ghost", "other", "known"]}
    )
    out = model.forecast_windows(init, controls, 1.0, torch.tensor([0, 1]))
    for b, slots in enumerate((["known", "ghost", "known"], ["ghost", "other", "known"])):
        for r, robot in enumerate(slots):
            cal_r = own if robot == "known" else fleet
            want = integrate_unicycle(init[b : b + 1, r : r + 1], cal_r.apply(controls[b : b + 1, r : r + 1]), 1.0)
            assert torch.allclose(out[b, r], want[0, 0], atol=1e-12), (b, r, robot)
    assert cal.for_robot("ghost") == fleet and cal.for_robot("known") == own
    # forecast() does not know the robots: the fleet fit everywhere; so does the fleet-wide baseline
    fleet_only = integrate_unicycle(init, fleet.apply(controls), 1.0)
    assert torch.allclose(model.forecast(init, controls, 1.0), fleet_only)
    fleet_model = CalibratedUnicycleForecaster(cal, per_robot=False)
    assert torch.allclose(fleet_model.forecast_windows(init, controls, 1.0, torch.tensor([0, 1])), fleet_only)
    with pytest.raises(DataError, match="not in the window index"):
        model.forecast_windows(init, controls, 1.0, torch.tensor([0, 7]))
    with pytest.raises(DataError, match="robots per window"):
        model.forecast_windows(init[:, :2], controls[:, :2], 1.0, torch.tensor([0, 1]))


# --- through a real dataset ----------------------------------------------------------------------

RAW_SCHEMA = pa.schema(
    [
        ("robot_id", pa.string()),
        ("ts", pa.timestamp("us", tz="UTC")),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("theta", pa.float64()),
        ("v", pa.float64()),
        ("omega", pa.float64()),
        ("source_file", pa.string()),
    ]
)


def _write_lake(lake, g):
    """Two days (train, val) of 1 Hz records at whole seconds (the resampled series equals them)."""
    days = [dict(TRUTH), {**TRUTH, NEWCOMER: (1.07, 0.95, 0.002)}]
    robots = [(day, robot, abc) for day, table in enumerate(days) for robot, abc in table.items()]
    poses, logged = corrupted_fleet(g, len(robots), SECONDS + 1, [abc for _, _, abc in robots])
    for day in range(len(days)):
        t0 = dt.datetime(DAY0.year, DAY0.month, DAY0.day, 8, tzinfo=dt.timezone.utc).timestamp() + day * 86400
        us = np.round((t0 + np.arange(SECONDS + 1)) * 1e6).astype(np.int64)
        tables = [
            pa.table(
                {
                    "robot_id": [robot] * us.shape[0],
                    "ts": pa.array(us, type=pa.timestamp("us", tz="UTC")),
                    "x": poses[i, :, 0],
                    "y": poses[i, :, 1],
                    "theta": poses[i, :, 2],
                    "v": logged[i, :, 0],
                    "omega": logged[i, :, 1],
                    "source_file": ["fixture"] * us.shape[0],
                },
                schema=RAW_SCHEMA,
            )
            for i, (d, robot, _) in enumerate(robots)
            if d == day
        ]
        folder = lake / "poses" / f"date={(DAY0 + dt.timedelta(days=day)).isoformat()}"
        folder.mkdir(parents=True)
        pq.write_table(
            pa.concat_tables(tables).sort_by([("robot_id", "ascending"), ("ts", "ascending")]),
            folder / "part-0.parquet",
        )
    return lake


@pytest.fixture(scope="module")
def corrupted_dataset(tmp_path_factory):
    """A built dataset (60 s windows, 4 of 5 robots each) of robots with known odometry errors."""
    root = tmp_path_factory.mktemp("calibration")
    lake = _write_lake(root / "lake", np.random.default_rng(7))
    info = build_dataset(lake, root / "datasets", DatasetConfig(window_s=60, slide_s=10, top_n=4, train_fraction=0.5))
    return info.path


def test_fit_calibration_on_a_built_dataset_recovers_every_robot(corrupted_dataset):
    ds = open_dataset(corrupted_dataset)
    cal = fit_calibration(ds, min_steps=600)
    assert cal.fitted_on["dataset"] == ds.id and cal.fitted_on["windows"] <= ds.n_windows("train") // 6 + 1
    assert sorted(cal.per_robot) == sorted(TRUTH) and cal.robots_fitted == len(TRUTH)
    for robot, abc in TRUTH.items():
        assert_close(cal.per_robot[robot], abc, tol=(5e-4, 1e-6, 1e-7))
    fleet_truth = np.mean(list(TRUTH.values()), axis=0)
    assert abs(cal.fleet.v_scale - fleet_truth[0]) < 0.03 and abs(cal.fleet.omega_scale - fleet_truth[1]) < 0.03
    assert NEWCOMER not in cal.per_robot


def _ade(model, ds, split="val"):
    errors = []
    for batch in ds.batches(split, ds.window_s, batch_size=16):
        if hasattr(model, "forecast_windows"):
            pred = model.forecast_windows(batch.initial_pose, batch.controls, batch.dt_s, batch.window_id)
        else:
            pred = model.forecast(batch.initial_pose, batch.controls, batch.dt_s)
        errors.append((pred[..., :2] - batch.poses[..., :2]).norm(dim=-1)[:, :, 1:].flatten())
    return float(torch.cat(errors).mean())


def test_calibrated_forecasts_beat_the_raw_unicycle_and_the_newcomer_uses_the_fleet_fit(corrupted_dataset):
    ds = open_dataset(corrupted_dataset)
    raw = _ade(UnicycleForecaster(), ds)
    fleet = _ade(analytic_baseline("calibrated_unicycle", dataset=ds), ds)
    per_robot_model = analytic_baseline("calibrated_unicycle_per_robot", dataset=corrupted_dataset)
    per_robot = _ade(per_robot_model, ds)
    assert per_robot < 0.5 * fleet and fleet < 0.5 * raw, (raw, fleet, per_robot)
    # the val-only robot's slots get the fleet's numbers
    batch = ds.take("val", np.arange(ds.n_windows("val")), ds.window_s)
    ids = calibration_module.window_robot_ids(ds)
    params = per_robot_model.window_params(batch.window_id, ds.top_n)
    slots = [
        (b, r) for b, w in enumerate(batch.window_id.tolist()) for r, robot in enumerate(ids[w]) if robot == NEWCOMER
    ]
    assert slots
    for b, r in slots:
        assert tuple(params[b, r].tolist()) == per_robot_model.calibration.fleet.as_tuple()


def test_calibration_json_round_trips_and_is_reused(corrupted_dataset, tmp_path, monkeypatch):
    import shutil

    folder = tmp_path / "ds"
    shutil.copytree(corrupted_dataset, folder)
    (folder / CALIBRATION_FILE).unlink(missing_ok=True)  # another test may have stored one already
    ds = open_dataset(folder)
    calls = []
    real_fit = calibration_module.fit_calibration
    monkeypatch.setattr(calibration_module, "fit_calibration", lambda *a, **k: calls.append(1) or real_fit(*a, **k))
    first = load_or_fit_calibration(ds)
    path = folder / CALIBRATION_FILE
    doc = json.loads(path.read_text())
    assert doc["dataset"] == ds.id and FleetCalibration.from_dict(doc) == first
    assert FleetCalibration.from_dict(json.loads(json.dumps(first.to_dict()))) == first
    mtime = path.stat().st_mtime_ns
    again = load_or_fit_calibration(open_dataset(folder))
    assert again == first and len(calls) == 1 and path.stat().st_mtime_ns == mtime
    assert not list(folder.glob(".tmp-*"))
    # fitted for another dataset id (or another min_steps): fitted again and replaced
    doc["dataset"] = "another-dataset"
    path.write_text(json.dumps(doc))
    refitted = load_or_fit_calibration(ds)
    assert (refitted.fleet, refitted.per_robot) == (first.fleet, first.per_robot) and len(calls) == 2
    assert json.loads(path.read_text())["dataset"] == ds.id
    load_or_fit_calibration(ds, min_steps=50)
    assert len(calls) == 3


def test_registry_names_aliases_and_the_missing_dataset():
    assert ANALYTIC == (
        "unicycle",
        "calibrated_unicycle",
        "calibrated_unicycle_per_robot",
        "constant_velocity",
        "stationary",
    )
    assert parse_baselines("stay,cv") == ("constant_velocity", "stationary")
    assert parse_baselines("cal_robot,uni,cal") == ("unicycle", "calibrated_unicycle", "calibrated_unicycle_per_robot")
    for name in ("calibrated_unicycle", "calibrated_unicycle_per_robot"):
        with pytest.raises(ConfigError, match="needs the dataset"):
            analytic_baseline(name)
    assert analytic_baseline("unicycle").name == "unicycle"
