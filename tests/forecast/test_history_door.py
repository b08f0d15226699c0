"""Every forecast door of a model with a history encoder takes the robots' past: Python, the CLI,
the serving frame and ``--lake --at``, which reads it from ``poses_1hz`` as a dataset stores it."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch
from test_forecast_from_lake import START, STATS, T0, _cli, _line, lake  # noqa: F401  (lake: a module fixture)

from pincode.core.errors import PincodeError
from pincode.forecast.from_lake import forecast_from_lake
from pincode.forecast.history import history_array
from pincode.forecast.service import Forecaster
from pincode.model.artifact import save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE

H = 20


@pytest.fixture(scope="module")
def history_model(tmp_path_factory):
    torch.manual_seed(0)
    config = ModelConfig(
        layout="per_robot",
        n_robots=4,
        latent_per_robot=4,
        ae_hidden=8,
        ae_layers=2,
        ae_skip=True,
        field_hidden=8,
        field_hidden_layers=1,
        unicycle_prior=True,
        field_inputs="latent_controls",
        history_s=H,
        history_hidden=8,
        history_features=3,
    )
    model = PINCoDE(config, STATS)
    with torch.no_grad():  # a field that is not zero, so the history visibly matters
        for p in model.vector_field.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return save_artifact(model, tmp_path_factory.mktemp("hmodel") / "model")


def _past(robot: str, seconds: range, shift: float = 0.0) -> pd.DataFrame:
    x, y, theta, v, omega = _line(T0 + 60 + np.array(list(seconds), dtype=float))
    return pd.DataFrame(
        {"robot_id": robot, "step": list(seconds), "x": x + shift, "y": y, "theta": theta, "v": v, "omega": omega}
    )


def _request():
    initial = pd.DataFrame({"robot_id": ["a", "b"], "x": [62.0, 5.0], "y": [3.0, 1.0], "theta": [0.0, 1.0]})
    controls = pd.DataFrame(
        [{"robot_id": r, "step": k, "v": 1.0, "omega": 0.1 * (r == "b")} for r in ("a", "b") for k in range(31)]
    )
    return initial, controls


def test_history_table_becomes_the_array_with_nan_where_not_logged():
    table = pd.concat([_past("a", range(-H, 0)), _past("b", range(-5, 0))])
    out = history_array(table, np.array(["b", "a", "c"]), H)
    assert out.shape == (3, H, 5)
    assert np.isfinite(out[1]).all() and np.isnan(out[2]).all()
    assert np.isnan(out[0, : H - 5]).all() and np.isfinite(out[0, H - 5 :]).all()
    assert out[1, -1, 0] == pytest.approx(_line(T0 + 59)[0])
    older = pd.concat([table, _past("a", range(-H - 10, -H))])
    assert np.array_equal(history_array(older, np.array(["b", "a", "c"]), H), out, equal_nan=True)


@pytest.mark.parametrize(
    "bad, message",
    [
        (_past("a", range(-3, 1)), "step 0 is not before the start"),
        (_past("zz", range(-3, 0)), "zz are not in the request"),
        (pd.concat([_past("a", range(-3, 0)), _past("a", range(-1, 0))]), "has step -1 twice"),
        (
            _past("a", range(-3, 0)).assign(v=[1.0, np.nan, 1.0]),
            "history row 1 .robot 'a', step -2.: x, y, theta, v, omega",
        ),
        (_past("a", range(-3, 0)).drop(columns="omega"), "missing column.s. omega"),
    ],
)
def test_a_bad_history_row_is_named(bad, message):
    with pytest.raises(PincodeError, match=message):
        history_array(bad, np.array(["a"]), H)


def test_python_door_needs_history_and_uses_it(history_model):
    forecaster = Forecaster.load(history_model)
    assert forecaster.history_s == H
    initial, controls = _request()
    # no history table: every robot is forecast as one that just started logging (an empty history)
    blank = forecaster.predict(initial, controls=controls, horizon_s=30)
    empty = forecaster.predict(initial, controls=controls, horizon_s=30, history=_past("a", range(-H, 0)).iloc[:0])
    assert np.array_equal(blank[["x", "y", "theta"]].to_numpy(), empty[["x", "y", "theta"]].to_numpy())
    history = pd.concat([_past("a", range(-H, 0)), _past("b", range(-8, 0))])
    answer = forecaster.predict(initial, controls=controls, horizon_s=30, history=history)
    pose0 = torch.tensor(initial[["x", "y", "theta"]].to_numpy(np.float32))[None]
    ctrl = torch.tensor(controls[["v", "omega"]].to_numpy(np.float32).reshape(2, 31, 2))[None]
    past = torch.tensor(history_array(history, np.array(["a", "b"]), H))[None]
    with torch.no_grad():
        want = forecaster.model.forecast(pose0, ctrl, 1.0, history=past)[0].numpy()
    got = answer[["x", "y", "theta"]].to_numpy().reshape(2, 31, 3)
    assert np.allclose(got, want, atol=1e-5)
    moved = forecaster.predict(initial, controls=controls, horizon_s=30, history=history.assign(v=2.0))
    assert not np.allclose(moved[["x", "y"]].to_numpy(), answer[["x", "y"]].to_numpy())
    # the serving frame: the same tables stacked, history included, give the same answer
    frame = pd.concat(
        [initial.assign(table="initial"), controls.assign(table="controls"), history.assign(table="history")]
    )
    served = forecaster.predict_frame(frame.reset_index(drop=True), horizon_s=30)
    assert np.allclose(served[["x", "y", "theta"]].to_numpy(), answer[["x", "y", "theta"]].to_numpy(), atol=1e-6)
    assert not np.allclose(blank[["x", "y"]].to_numpy(), answer[["x", "y"]].to_numpy()), "the history is read"
    # a window frame carries no history: forecast as robots without a past, like the request without one
    steps = np.arange(31)
    window = pd.DataFrame(
        {
            "window_id": 0,
            "robot": np.repeat([0, 1], 31),
            "step": np.tile(steps, 2),
            "v": controls["v"].to_numpy(),
            "omega": controls["omega"].to_numpy(),
            "x0": np.repeat(initial["x"].to_numpy(), 31),
            "y0": np.repeat(initial["y"].to_numpy(), 31),
            "theta0": np.repeat(initial["theta"].to_numpy(), 31),
        }
    )
    framed = forecaster.predict_frame(window)
    assert np.allclose(framed[["x", "y"]].to_numpy(), blank[["x", "y"]].to_numpy(), atol=1e-5)


def test_cli_door_reads_a_history_file(tmp_path, capsys, history_model):
    initial, controls = _request()
    history = pd.concat([_past("a", range(-H, 0)), _past("b", range(-8, 0))])
    for name, table in (("initial", initial), ("controls", controls), ("history", history)):
        table.to_csv(tmp_path / f"{name}.csv", index=False)
    args = (
        "--model",
        history_model,
        "--initial",
        tmp_path / "initial.csv",
        "--controls",
        tmp_path / "controls.csv",
        "--horizon",
        "30",
        "--out",
        tmp_path / "out.csv",
    )
    code, _, err = _cli(capsys, *args)
    assert code == 0, err  # no history: forecast as robots without a past
    blank = Forecaster.load(history_model).predict(initial, controls=controls, horizon_s=30)
    assert np.allclose(
        pd.read_csv(tmp_path / "out.csv")[["x", "y"]].to_numpy(), blank[["x", "y"]].to_numpy(), atol=1e-5
    )
    code, _, err = _cli(capsys, *args, "--history", tmp_path / "history.csv")
    assert code == 0, err
    want = Forecaster.load(history_model).predict(initial, controls=controls, horizon_s=30, history=history)
    assert np.allclose(
        pd.read_csv(tmp_path / "out.csv")[["x", "y", "theta"]].to_numpy(),
        want[["x", "y", "theta"]].to_numpy(),
        atol=1e-5,
    )


def test_lake_door_reads_the_past_from_poses_1hz(lake, history_model):  # noqa: F811
    forecaster = Forecaster.load(history_model)
    lines: list[str] = []
    at = START + pd.Timedelta(seconds=30)
    answer = forecast_from_lake(forecaster, lake, at, horizon_s=20, robots=["line", "arc"], report=lines.append)
    assert any(f"history: the last {H} s of each robot from poses_1hz (2 of 2 robots complete" in x for x in lines)
    past = answer.request.history
    assert past.shape == (2, H, 5)
    # the straight-line robot's 1 Hz past: x = 2 + s at second s after 08:00, exactly its log
    line = past[list(answer.request.robot_ids).index("line")]
    seconds = 30 + np.arange(-H, 0)
    assert np.allclose(line[:, 0], 2.0 + seconds, atol=1e-3) and np.allclose(line[:, 3], 1.0, atol=1e-3)
    # 10 s after the logs begin, only 10 s of history exist
    early = forecast_from_lake(forecaster, lake, START + pd.Timedelta(seconds=10), horizon_s=20, robots=["line"])
    assert np.isfinite(early.request.history[0]).all(axis=-1).sum() in (9, 10)
