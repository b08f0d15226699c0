"""The plan context of a forecast request (``initial``'s ``plan_kind, plan_end_s``): read, checked, served."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from pincode.core.errors import PincodeError
from pincode.data.plan_context import PLAN_KINDS, UNKNOWN_KIND, context_of, no_context
from pincode.forecast.plan_columns import request_plan_context
from pincode.forecast.service import Forecaster
from pincode.model.artifact import save_artifact
from pincode.model.pincode_model import PINCoDE
from tests.model.synthetic_history import full_model_config

STATS = {"x_mean": 20.0, "y_mean": 10.0, "pos_std": 8.0, "v_std": 0.5, "omega_std": 0.3}


@pytest.fixture(scope="module")
def plan_model(tmp_path_factory):
    torch.manual_seed(0)
    model = PINCoDE(full_model_config(0, n_robots=2, plan_context=True), STATS)
    with torch.no_grad():  # a field that is not zero, so the context visibly matters
        for p in model.vector_field.parameters():
            p.add_(0.2 * torch.randn_like(p))
    return save_artifact(model, tmp_path_factory.mktemp("pmodel") / "model")


def _request(kinds, ends):
    initial = pd.DataFrame(
        {
            "robot_id": ["a", "b"],
            "x": [2.0, 5.0],
            "y": [3.0, 1.0],
            "theta": [0.0, 1.0],
            "plan_kind": kinds,
            "plan_end_s": ends,
        }
    )
    controls = pd.DataFrame(
        [{"robot_id": r, "step": k, "v": 1.0 * (k < 8), "omega": 0.0} for r in ("a", "b") for k in range(21)]
    )
    return initial, controls


def test_the_columns_become_each_robots_context_and_empty_cells_nothing_known():
    initial, _ = _request(["fetch", None], [8.0, None])
    got = request_plan_context(initial, np.array(["a", "b"]))
    np.testing.assert_array_equal(got[0], context_of(PLAN_KINDS.index("fetch"), 8.0))
    np.testing.assert_array_equal(got[1], no_context(()))
    no_kind = request_plan_context(
        initial.assign(plan_kind=[None, None], plan_end_s=[-4.0, None]), np.array(["a", "b"])
    )
    np.testing.assert_array_equal(no_kind[0], context_of(UNKNOWN_KIND, -4.0))
    assert request_plan_context(initial.drop(columns=["plan_kind", "plan_end_s"]), np.array(["a", "b"])) is None


@pytest.mark.parametrize(
    "change, message",
    [
        ({"plan_end_s": [None, None]}, "robot 'a' has a plan_kind \\('fetch'\\) but no plan_end_s"),
        ({"plan_end_s": [np.inf, None]}, "robot 'a' has plan_end_s inf"),
    ],
)
def test_a_bad_plan_cell_is_named(change, message):
    initial, _ = _request(["fetch", None], [8.0, None])
    with pytest.raises(PincodeError, match=message):
        request_plan_context(initial.assign(**change), np.array(["a", "b"]))
    with pytest.raises(PincodeError, match="'plan_kind' needs 'plan_end_s'"):
        request_plan_context(initial.drop(columns=["plan_end_s"]), np.array(["a", "b"]))


def test_the_python_and_serving_doors_pass_the_context_to_a_model_that_reads_it(plan_model):
    forecaster = Forecaster.load(plan_model)
    fetch = forecaster.predict(*_request(["fetch", "fetch"], [8.0, 8.0]), horizon_s=20)
    park = forecaster.predict(*_request(["park", "park"], [8.0, 8.0]), horizon_s=20)
    assert not np.allclose(fetch[["x", "y"]].to_numpy(), park[["x", "y"]].to_numpy())
    initial, controls = _request(["fetch", "fetch"], [8.0, 8.0])
    unknown = forecaster.predict(initial.drop(columns=["plan_kind", "plan_end_s"]), controls=controls, horizon_s=20)
    blank = forecaster.predict(*_request([None, None], [None, None]), horizon_s=20)
    np.testing.assert_array_equal(unknown[["x", "y", "theta"]].to_numpy(), blank[["x", "y", "theta"]].to_numpy())
    frame = pd.concat([initial.assign(table="initial"), controls.assign(table="controls")]).reset_index(drop=True)
    served = forecaster.predict_frame(frame, horizon_s=20)
    assert np.allclose(served[["x", "y", "theta"]].to_numpy(), fetch[["x", "y", "theta"]].to_numpy(), atol=1e-6)
