"""The simulator's 1 Hz truth and the diagnostic ``unicycle_true_controls`` on a real simulated lake."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from pincode.baselines.registry import BASELINES, DIAGNOSTIC, analytic_baseline, parse_baselines
from pincode.core.errors import ConfigError, DataError
from pincode.core.unicycle import integrate_unicycle
from pincode.data.config import DatasetConfig
from pincode.eval.evaluate import evaluate
from pincode.sim import SimConfig, simulate, true_day
from pincode.sim.truth import true_day_1hz

SIM = SimConfig(robots=4, days=3, seed=5, workers=1)


@pytest.fixture(scope="module")
def truth():
    return true_day_1hz(SIM, 0)


def test_true_poses_are_the_simulators_trajectories_at_whole_seconds(truth):
    _, _, trajectories = true_day(SIM, 0)
    per_s = int(SIM.internal_hz)
    for robot, traj in enumerate(trajectories):
        k = np.arange(86400) * per_s
        np.testing.assert_array_equal(truth[robot, :, 0], traj.x[k])
        np.testing.assert_array_equal(truth[robot, :, 1], traj.y[k])
    assert np.all(np.abs(truth[..., 2]) <= np.pi)


def test_one_second_of_true_controls_lands_on_the_next_true_pose(truth):
    """Controls and poses agree in sign, frame and units: a 1 s unicycle step from the true pose ends
    within centimetres of the next true position, and a rotation's heading five times closer than with
    omega's sign flipped (not closer still: linear controls between 1 Hz samples cut a rotation's peak,
    about 0.14 rad a second here; that is the 1 Hz floor the diagnostic shows)."""
    moving = (np.abs(truth[..., 3]) > 0.3) | (np.abs(truth[..., 4]) > 0.3)  # (robot, second)
    robot, second = np.nonzero(moving[:, :-1])
    pose = torch.from_numpy(truth[robot, second, :3])[:, None]
    controls = torch.from_numpy(np.stack([truth[robot, second, 3:], truth[robot, second + 1, 3:]], axis=1))[:, None]
    rotating = np.abs(truth[robot, second, 4]) > 0.3

    def miss(c: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        pred = integrate_unicycle(pose, c, 1.0)[:, 0, 1].numpy()
        heading = np.abs(np.angle(np.exp(1j * (pred[:, 2] - truth[robot, second + 1, 2]))))
        return np.hypot(*(pred[:, :2] - truth[robot, second + 1, :2]).T), heading[rotating]

    position, heading = miss(controls)
    _, heading_flipped = miss(controls * torch.tensor([1.0, -1.0], dtype=controls.dtype))
    assert len(position) > 1000 and len(heading) > 100
    assert np.median(position) < 0.02 and np.quantile(position, 0.99) < 0.2
    assert np.median(heading) < 0.25 and np.median(heading_flipped) > 5 * np.median(heading)


def test_parked_robots_have_zero_true_controls(truth):
    still = np.all(np.diff(truth[..., :3], axis=1) == 0, axis=-1)  # the pose does not change over the next second
    assert still.sum() > 1000
    assert np.abs(truth[:, :-1][still][:, 3:]).max() < 1e-9


def test_true_day_refuses_a_negative_day_or_an_unknown_robot():
    with pytest.raises(ValueError, match="day_index"):
        true_day_1hz(SIM, -1)
    with pytest.raises(ValueError, match="outside the fleet of 4"):
        true_day_1hz(SIM, 0, robots=[7])


def test_the_diagnostic_is_asked_for_by_name_never_by_all():
    assert "unicycle_true_controls" not in parse_baselines("all") and DIAGNOSTIC[0] not in BASELINES
    assert parse_baselines("all,true") == BASELINES + DIAGNOSTIC
    assert parse_baselines("uni,true") == ("unicycle", "unicycle_true_controls")
    with pytest.raises(ConfigError, match="needs the dataset and the \\[simulate\\] config"):
        analytic_baseline("unicycle_true_controls")


@pytest.fixture(scope="module")
def simulated_dataset(tmp_path_factory):
    """A real lake of 4 simulated robots over 3 days, built into 60 s windows (the last day is test)."""
    from pincode.data.build import build_dataset
    from pincode.lake.config import IngestConfig
    from pincode.lake.ingest import ingest

    root = tmp_path_factory.mktemp("true-controls")
    simulate(SIM, root / "sim")
    ingest(root / "sim" / "poses", root / "lake", IngestConfig())
    config = DatasetConfig(window_s=60, slide_s=10, top_n=3, train_fraction=0.5, test_fraction=0.34)
    return build_dataset(root / "lake", root / "ds", config).path


def test_true_controls_beat_the_logged_odometry_on_the_test_day(simulated_dataset):
    from pincode.data.loader import open_dataset

    ds = open_dataset(simulated_dataset)
    models = {
        "unicycle": analytic_baseline("unicycle"),
        "unicycle_true_controls": analytic_baseline("unicycle_true_controls", dataset=ds, sim_config=SIM),
    }
    result = evaluate(models, simulated_dataset, (5, 60), split="test")
    ade = {name: r.metrics[60].ade_m for name, r in result.models.items()}
    assert result.windows > 100
    assert ade["unicycle_true_controls"] < 0.8 * ade["unicycle"], ade
    assert result.models["unicycle_true_controls"].metrics[5].ade_m < result.models["unicycle"].metrics[5].ade_m


def test_a_lake_of_another_seed_is_refused_not_scored(simulated_dataset):
    from pincode.data.loader import open_dataset

    ds = open_dataset(simulated_dataset)
    other = analytic_baseline("unicycle_true_controls", dataset=ds, sim_config=dataclasses.replace(SIM, seed=6))
    with pytest.raises(DataError, match="not written by this \\[simulate\\] config \\(seed 6"):
        evaluate({"unicycle_true_controls": other}, simulated_dataset, (60,), split="test")
    smaller = dataclasses.replace(SIM, robots=2)
    with pytest.raises(DataError, match="never simulated"):
        analytic_baseline("unicycle_true_controls", dataset=ds, sim_config=smaller)
    with pytest.raises(DataError, match="needs the window ids"):
        other.forecast(torch.zeros(1, 3, 3), torch.zeros(1, 3, 61, 2), 1.0)
