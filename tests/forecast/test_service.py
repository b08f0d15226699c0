"""The floor forecast interface: any number of robots, row-order independence, plans, errors, the CLI."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import torch

from pincode.core.errors import PincodeError
from pincode.forecast.service import Forecaster
from pincode.model.artifact import save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.registry.config import TrackingConfig

STATS = {"x_mean": 20.0, "y_mean": 10.0, "pos_std": 8.0, "v_std": 0.5, "omega_std": 0.3}


def _model_folder(tmp_path, layout: str):
    torch.manual_seed(0)
    config = ModelConfig(
        layout=layout, n_robots=4, latent_per_robot=3, ae_hidden=8, ae_layers=2, field_hidden=8, field_hidden_layers=1
    )
    folder = tmp_path / f"model-{layout}"
    save_artifact(PINCoDE(config, STATS), folder)
    return folder


def _floor(n: int, horizon: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    ids = [f"r{i:03d}" for i in range(n)]
    initial = pd.DataFrame(
        {"robot_id": ids, "x": rng.uniform(0, 40, n), "y": rng.uniform(0, 20, n), "theta": rng.uniform(-3, 3, n)}
    )
    controls = pd.DataFrame(
        {
            "robot_id": np.repeat(ids, horizon + 1),
            "step": np.tile(np.arange(horizon + 1), n),
            "v": rng.uniform(0, 1.2, n * (horizon + 1)),
            "omega": rng.uniform(-0.3, 0.3, n * (horizon + 1)),
        }
    )
    return initial, controls


@pytest.mark.parametrize("layout", ["per_robot", "joint"])
def test_any_number_of_robots_and_row_order_does_not_matter(tmp_path, layout):
    forecaster = Forecaster.load(_model_folder(tmp_path, layout))
    initial, controls = _floor(11, 8)
    out = forecaster.predict(initial, controls=controls, horizon_s=8)
    assert len(out) == 11 * 9 and list(out.columns) == ["robot_id", "step", "x", "y", "theta"]
    assert np.isfinite(out[["x", "y", "theta"]].to_numpy()).all()
    perm = np.random.default_rng(3).permutation(11)
    shuffled = forecaster.predict(initial.iloc[perm], controls=controls.sample(frac=1, random_state=1), horizon_s=8)
    merged = out.merge(shuffled, on=["robot_id", "step"], suffixes=("", "_p"))
    assert len(merged) == len(out)
    np.testing.assert_allclose(
        merged[["x", "y", "theta"]].to_numpy(), merged[["x_p", "y_p", "theta_p"]].to_numpy(), atol=1e-5
    )
    assert list(shuffled["robot_id"].unique()) == list(initial.iloc[perm]["robot_id"])


def test_waypoints_give_the_same_forecast_as_their_controls(tmp_path):
    forecaster = Forecaster.load(_model_folder(tmp_path, "per_robot"))
    initial = pd.DataFrame({"robot_id": ["a", "b"], "x": [0.0, 5.0], "y": [0.0, 5.0], "theta": [0.0, 1.0]})
    waypoints = pd.DataFrame(
        {
            "robot_id": ["a", "a", "b", "b"],
            "x": [0.0, 6.0, 5.0, 5.0],
            "y": [0.0, 0.0, 5.0, 5.0],
            "theta": [0.0, 0.0, 1.0, 2.0],
            "ts": [0.0, 6.0, 0.0, 2.0],
        }
    )
    controls = pd.DataFrame(
        {
            "robot_id": ["a"] * 7 + ["b"] * 7,
            "step": list(range(7)) * 2,
            "v": [0.5] + [1.0] * 5 + [0.5] + [0.0] * 7,
            "omega": [0.0] * 7 + [0.25, 0.5, 0.25] + [0.0] * 4,
        }
    )
    from_plan = forecaster.predict(initial, waypoints=waypoints, horizon_s=6, plan=None)
    from_controls = forecaster.predict(initial, controls=controls, horizon_s=6)
    np.testing.assert_allclose(
        from_plan[["x", "y", "theta"]].to_numpy(), from_controls[["x", "y", "theta"]].to_numpy(), atol=1e-6
    )


def test_start_time_gives_timestamps(tmp_path):
    forecaster = Forecaster.load(_model_folder(tmp_path, "per_robot"))
    initial, controls = _floor(3, 4)
    start = pd.Timestamp("2026-11-02 08:00:00", tz="UTC")
    initial["ts"] = start
    controls["ts"] = start + pd.to_timedelta(controls.pop("step"), unit="s")
    out = forecaster.predict(initial, controls=controls, horizon_s=4)
    assert out["ts"].iloc[-1] == start + pd.Timedelta(seconds=4)


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda i, c: (i, c[c.robot_id != "r002"]), "no controls for robot\\(s\\) r002"),
        (lambda i, c: (i, c[c.step <= 5]), "has no finite \\(v, omega\\) at step 6"),
        (lambda i, c: (i.assign(x=[np.nan] + [1.0] * 4), c), "NaN or infinite values for robot 'r000'"),
        (lambda i, c: (i.drop(columns="theta"), c), "missing column\\(s\\) theta"),
        (lambda i, c: (pd.concat([i, i.iloc[:1]]), c), "robot 'r000' appears more than once"),
    ],
)
def test_bad_input_is_a_clear_error(tmp_path, mutate, match):
    forecaster = Forecaster.load(_model_folder(tmp_path, "per_robot"))
    initial, controls = _floor(5, 8)
    initial, controls = mutate(initial, controls)
    with pytest.raises(PincodeError, match=match):
        forecaster.predict(initial, controls=controls, horizon_s=8)


def test_joint_model_needs_a_full_group_and_unknown_models_are_refused(tmp_path):
    forecaster = Forecaster.load(_model_folder(tmp_path, "joint"))
    initial, controls = _floor(3, 4)
    with pytest.raises(PincodeError, match="groups of 4 robots; got only 3"):
        forecaster.predict(initial, controls=controls, horizon_s=4)
    with pytest.raises(PincodeError, match="does not exist"):
        Forecaster.load(tmp_path / "nowhere")


def test_a_registry_uri_needs_the_tracking_config_and_its_model_name(tmp_path):
    with pytest.raises(PincodeError, match="needs the profile's tracking config"):
        Forecaster.load("models:/pincode-forecaster@champion", download_dir=tmp_path)
    with pytest.raises(PincodeError, match="'pincode-forecaster' is not this profile's 'pincode-forecaster-demo'"):
        Forecaster.load("models:/pincode-forecaster@champion", TrackingConfig(model_name="pincode-forecaster-demo"))


def test_cli_round_trip_with_plot(tmp_path):
    folder = _model_folder(tmp_path, "per_robot")
    initial, controls = _floor(12, 10)
    initial.to_parquet(tmp_path / "initial.parquet")
    controls.to_csv(tmp_path / "controls.csv", index=False)
    out, png = tmp_path / "forecast.csv", tmp_path / "floor.png"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pincode",
            "forecast",
            "--model",
            str(folder),
            "--initial",
            str(tmp_path / "initial.parquet"),
            "--controls",
            str(tmp_path / "controls.csv"),
            "--horizon",
            "10",
            "--out",
            str(out),
            "--plot",
            str(png),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    result = pd.read_csv(out)
    assert len(result) == 12 * 11 and set(result.robot_id) == set(initial.robot_id)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    direct = Forecaster.load(folder).predict(initial, controls=controls, horizon_s=10)
    np.testing.assert_allclose(result[["x", "y"]].to_numpy(), direct[["x", "y"]].to_numpy(), atol=1e-6)


def test_cli_needs_exactly_one_control_source(tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pincode",
            "forecast",
            "--model",
            "m",
            "--initial",
            "i.csv",
            "--out",
            str(tmp_path / "o.csv"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "exactly one of --controls or --waypoints" in done.stderr
