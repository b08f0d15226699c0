"""ADE, FDE, heading error and the moving/standing split against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from pincode.core.errors import DataError
from pincode.eval.metrics import MetricAccumulator, ade, fde, heading_error


def _truth_and_pred():
    """One window, two robots, t = 0..4. Robot 0 moves 1 m/s along x; robot 1 stands at (5, 5).

    The prediction of robot 0 is off by (0, 1), (0, 2), (0, 3), (0, 4) m at t = 1..4 (and exact at
    t = 0); robot 1 is predicted 3-4-5 off, i.e. 5 m, at every t >= 1, and its heading 0.5 rad off.
    """
    truth = torch.zeros(1, 2, 5, 3)
    truth[0, 0, :, 0] = torch.arange(5.0)
    truth[0, 1, :, :2] = 5.0
    pred = truth.clone()
    pred[0, 0, 1:, 1] = torch.arange(1.0, 5.0)
    pred[0, 1, 1:, 0] += 3.0
    pred[0, 1, 1:, 1] += 4.0
    pred[0, 1, 1:, 2] = 0.5
    return pred, truth


def test_ade_and_fde_by_hand():
    pred, truth = _truth_and_pred()
    # ADE@2: robot 0 mean(1, 2) = 1.5, robot 1 mean(5, 5) = 5 -> 3.25; FDE@2: (2 + 5) / 2
    assert ade(pred, truth, 2) == pytest.approx(3.25)
    assert fde(pred, truth, 2) == pytest.approx(3.5)
    # ADE@4: robot 0 mean(1..4) = 2.5 -> (2.5 + 5) / 2; FDE@4: (4 + 5) / 2
    assert ade(pred, truth, 4) == pytest.approx(3.75)
    assert fde(pred, truth, 4) == pytest.approx(4.5)


def test_accumulator_matches_hand_values_and_splits_moving_from_standing():
    pred, truth = _truth_and_pred()
    acc = MetricAccumulator((2, 4), dt_s=1.0, moving_threshold_m=0.5)
    acc.update(pred, truth)
    res = acc.result()
    assert res[4].ade_m == pytest.approx(3.75) and res[4].fde_m == pytest.approx(4.5)
    assert res[2].ade_m == pytest.approx(3.25) and res[2].fde_m == pytest.approx(3.5)
    assert res[4].ade_moving_m == pytest.approx(2.5) and res[4].ade_standing_m == pytest.approx(5.0)
    assert (res[4].moving, res[4].standing) == (1, 1)
    assert res[4].heading_rad == pytest.approx(0.25)  # (0 + 0.5) / 2
    np.testing.assert_allclose(res[4].trajectory_ade_m, [2.5, 5.0])
    assert res[4].quantiles()["max"] == pytest.approx(5.0)


def test_jitter_of_a_parked_robot_does_not_count_as_moving():
    truth = torch.zeros(1, 1, 61, 3)
    truth[0, 0, 1::2, 0] = 0.1  # 0.1 m localisation jitter every other second: 6 m of "path"
    acc = MetricAccumulator((60,), moving_threshold_m=0.5)
    acc.update(truth.clone(), truth)
    assert acc.result()[60].standing == 1


def test_moving_split_uses_the_path_over_the_horizon():
    truth = torch.zeros(1, 1, 11, 3)
    truth[0, 0, 6:, 0] = torch.arange(1.0, 6.0)  # starts moving after t = 5
    acc = MetricAccumulator((5, 10), moving_threshold_m=0.5)
    acc.update(truth.clone(), truth)
    res = acc.result()
    assert (res[5].moving, res[10].moving) == (0, 1)
    assert res[5].ade_moving_m is None and res[10].ade_standing_m is None


def test_streaming_over_batches_equals_one_batch():
    g = torch.Generator().manual_seed(0)
    truth = torch.randn(10, 3, 21, 3, generator=g).cumsum(dim=2)
    pred = truth + 0.3 * torch.randn(truth.shape, generator=g)
    one, many = MetricAccumulator((5, 20)), MetricAccumulator((5, 20))
    one.update(pred, truth)
    for i in range(0, 10, 3):
        many.update(pred[i : i + 3], truth[i : i + 3])
    a, b = one.result(), many.result()
    for h in (5, 20):
        assert a[h].ade_m == pytest.approx(b[h].ade_m) and a[h].fde_m == pytest.approx(b[h].fde_m)
        assert a[h].ade_m == pytest.approx(ade(pred, truth, h), rel=1e-6)


def test_ground_truth_scores_zero():
    truth = torch.randn(4, 2, 11, 3).cumsum(dim=2)
    acc = MetricAccumulator((5, 10))
    acc.update(truth.clone(), truth)
    for m in acc.result().values():
        assert m.ade_m == 0 and m.fde_m == 0 and m.heading_rad == 0


def test_heading_error_wraps_around_pi():
    a = torch.tensor([[[[0.0, 0.0, math.pi - 0.1]]]])
    b = torch.tensor([[[[0.0, 0.0, -math.pi + 0.1]]]])
    assert heading_error(a, b).item() == pytest.approx(0.2, abs=1e-6)


def test_horizon_longer_than_the_data_is_refused():
    truth = torch.zeros(1, 1, 11, 3)
    with pytest.raises(DataError, match="horizon 20 s is longer than the 10 s of data"):
        ade(truth, truth, 20)
    with pytest.raises(DataError, match="shorter than the longest horizon 20 s"):
        MetricAccumulator((5, 20)).update(truth, truth)
    with pytest.raises(DataError, match="whole number"):
        MetricAccumulator((2.5,))
