"""The registered pyfunc: a real `mlflow server` process, then `mlflow models serve` on @champion.

The model is a small, untrained PINCoDE saved with ``save_artifact``; what is tested is that the
registry round trip and the scoring server reproduce exactly what the model forecasts in-process.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from pincode.core.errors import PincodeError
from pincode.core.stats import NormStats
from pincode.forecast.pyfunc import INPUT_COLUMNS, forecast_frame, log_forecaster
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.registry.config import TrackingConfig
from pincode.registry.tracking import Tracker

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    torch.manual_seed(0)
    cfg = ModelConfig(n_robots=2, latent_per_robot=2, ae_hidden=8, ae_layers=2, field_hidden=8, field_hidden_layers=1)
    folder = tmp_path_factory.mktemp("artifact") / "model"
    save_artifact(PINCoDE(cfg, NormStats(x_mean=1.0, y_mean=2.0, pos_std=3.0)), folder)
    return folder


def frame(robots=2, steps=6):
    rows = [[0, r, k, 0.4 + 0.2 * r, 0.1, 1.0 * r, 0.5, 0.2] for r in range(robots) for k in range(steps)]
    rows += [[7, r, k, 0.3, -0.1, 2.0, -1.0 * r, -1.0] for r in range(robots) for k in range(steps)]
    return pd.DataFrame(rows, columns=list(INPUT_COLUMNS))


def test_forecast_frame_matches_the_model(model_dir):
    model = load_artifact(model_dir)
    df = frame()
    out = forecast_frame(model, df.sample(frac=1.0, random_state=0))  # row order must not matter
    assert list(out.columns) == ["window_id", "robot", "step", "x", "y", "theta"] and len(out) == len(df)
    init = torch.tensor([[[0.0, 0.5, 0.2], [1.0, 0.5, 0.2]], [[2.0, 0.0, -1.0], [2.0, -1.0, -1.0]]])
    ctl = torch.tensor(df[["v", "omega"]].to_numpy(np.float32)).reshape(2, 2, 6, 2)
    with torch.no_grad():
        direct = model.forecast(init, ctl, 1.0).numpy().reshape(-1, 3)
    np.testing.assert_allclose(out[["x", "y", "theta"]].to_numpy(), direct, rtol=1e-5, atol=1e-5)
    with pytest.raises(PincodeError, match="missing column"):
        forecast_frame(model, df.drop(columns=["omega"]))
    with pytest.raises(PincodeError, match="every"):
        forecast_frame(model, df.iloc[:-1])


@pytest.mark.slow
def test_champion_is_served_by_mlflow_models_serve(model_dir, mlflow_server, tmp_path):
    tracker = Tracker(TrackingConfig(tracking_uri=mlflow_server, model_name="pincode-forecaster-serve"))
    run_id = tracker.start_run("serve", {"n": 1})
    version = tracker.register(log_forecaster(tracker, run_id, model_dir), run_id, {"ade_m.60s": 1.0})
    tracker.end_run(run_id)
    tracker.promote(version, "serving test")

    env = dict(os.environ, MLFLOW_TRACKING_URI=mlflow_server)
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "infra" / "serve_check.py"),
            "--model-uri",
            "models:/pincode-forecaster-serve@champion",
            "--robots",
            "2",
            "--steps",
            "5",
            "--out",
            str(tmp_path),
            "--log",
            str(tmp_path / "serve.log"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr + (tmp_path / "serve.log").read_text()[-3000:]
    assert "answered 10 poses" in proc.stdout
    request = json.loads((tmp_path / "request.json").read_text())["dataframe_split"]
    served = pd.DataFrame(json.loads((tmp_path / "response.json").read_text())["predictions"])
    expected = forecast_frame(load_artifact(model_dir), pd.DataFrame(request["data"], columns=request["columns"]))
    np.testing.assert_allclose(
        served[["x", "y", "theta"]].to_numpy(), expected[["x", "y", "theta"]].to_numpy(), atol=1e-5
    )
