"""The serving door: one request frame (stacked DESIGN §2 tables, or windows) answered by the one implementation."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from pincode.core.errors import PincodeError
from pincode.forecast.service import WINDOW_COLUMNS, WINDOW_OUTPUT_COLUMNS, Forecaster
from pincode.model.artifact import save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE

STATS = {"x_mean": 20.0, "y_mean": 10.0, "pos_std": 8.0, "v_std": 0.5, "omega_std": 0.3}


def _model(layout):
    torch.manual_seed(0)
    return PINCoDE(
        ModelConfig(
            layout=layout,
            n_robots=4,
            latent_per_robot=3,
            ae_hidden=8,
            ae_layers=2,
            field_hidden=8,
            field_hidden_layers=1,
        ),
        STATS,
    )


def _tables(n=9, horizon=6, seed=0):
    rng = np.random.default_rng(seed)
    ids = [f"r{i:02d}" for i in range(n)]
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


def _stacked(**tables):
    return pd.concat([t.assign(table=name) for name, t in tables.items()], ignore_index=True)


@pytest.mark.parametrize("layout", ["joint", "per_robot"])
def test_stacked_tables_answer_as_predict(layout):
    forecaster = Forecaster(_model(layout))
    initial, controls = _tables()
    expected = forecaster.predict(initial, controls=controls, horizon_s=6)
    got = forecaster.predict_frame(_stacked(initial=initial, controls=controls).sample(frac=1.0, random_state=0))
    key = ["robot_id", "step"]  # rows follow the initial rows' order, here shuffled
    pd.testing.assert_frame_equal(
        got.sort_values(key).reset_index(drop=True), expected.sort_values(key).reset_index(drop=True), atol=1e-5
    )
    start = pd.Timestamp("2026-01-05 08:00:00", tz="UTC")
    waypoints = pd.DataFrame(
        {
            "robot_id": initial["robot_id"],
            "x": initial["x"] + 2,
            "y": initial["y"],
            "theta": 0.0,
            "ts": (start + pd.Timedelta(seconds=4)).strftime("%Y-%m-%dT%H:%M:%SZ"),
        }
    )
    timed = initial.assign(ts=start.strftime("%Y-%m-%dT%H:%M:%SZ"))
    out = forecaster.predict_frame(_stacked(initial=timed, waypoints=waypoints), horizon_s=5)
    assert out["ts"].iloc[-1] == "2026-01-05T08:00:05Z" and len(out) == 9 * 6


def test_batched_floors_equal_one_floor_at_a_time():
    forecaster = Forecaster(_model("joint"))
    g = torch.Generator().manual_seed(1)
    pose0 = torch.rand(3, 10, 3, generator=g) * torch.tensor([40.0, 20.0, 6.0])
    controls = torch.rand(3, 10, 7, 2, generator=g)
    batched = forecaster.forecast(pose0, controls, 1.0)
    for b in range(3):
        one = forecaster.forecast_array(pose0[b].numpy(), controls[b].numpy())
        np.testing.assert_allclose(batched[b].numpy(), one, atol=1e-5)


def test_window_frame_and_request_errors():
    forecaster = Forecaster(_model("joint"))
    rows = [[w, r, k, 0.5, 0.1, 3.0 * r, 2.0 * w, 0.3] for w in range(2) for r in range(5) for k in range(4)]
    frame = pd.DataFrame(rows, columns=list(WINDOW_COLUMNS))
    out = forecaster.predict_frame(frame.sample(frac=1.0, random_state=2))
    assert tuple(out.columns) == WINDOW_OUTPUT_COLUMNS and len(out) == 40  # 5 robots: joint of 4 in 2 groups
    with pytest.raises(PincodeError, match="missing column"):
        forecaster.predict_frame(frame.drop(columns=["v"]))
    initial, controls = _tables()
    with pytest.raises(PincodeError, match="unknown table"):
        forecaster.predict_frame(_stacked(initial=initial, control=controls))
    with pytest.raises(PincodeError, match="horizon_s"):
        forecaster.predict_frame(_stacked(initial=initial, waypoints=controls.assign(x=0.0, y=0.0, theta=0.0, ts=0.0)))
    with pytest.raises(PincodeError, match="no controls for robot"):
        forecaster.predict_frame(_stacked(initial=initial, controls=controls[controls.robot_id != "r03"]))


def test_the_pyfunc_answers_stacked_tables_through_its_signature(tmp_path):
    import mlflow.pyfunc

    from pincode.forecast.pyfunc import pyfunc_signature
    from pincode.registry.tracking import MODEL_ARTIFACT

    folder = save_artifact(_model("joint"), tmp_path / "model")
    code = tmp_path / "pyfunc_code.py"
    code.write_text(
        "import mlflow\nfrom pincode.forecast.pyfunc import ForecasterPyfunc\n\n"
        "mlflow.models.set_model(ForecasterPyfunc())\n"
    )
    mlflow.pyfunc.save_model(
        tmp_path / "logged",
        python_model=str(code),
        artifacts={MODEL_ARTIFACT: str(folder)},
        signature=pyfunc_signature(),
        pip_requirements=["torch"],
    )
    served = mlflow.pyfunc.load_model(str(tmp_path / "logged"))
    initial, controls = _tables(n=6, horizon=5)
    got = served.predict(_stacked(initial=initial, controls=controls), params={"horizon_s": 5})
    expected = Forecaster(_model("joint")).predict(initial, controls=controls, horizon_s=5)
    np.testing.assert_allclose(got[["x", "y", "theta"]].to_numpy(), expected[["x", "y", "theta"]].to_numpy(), atol=1e-5)
    assert list(got["robot_id"]) == list(expected["robot_id"])
