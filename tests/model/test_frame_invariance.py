"""No dependence on the map's frame: a lake rotated and translated, stats recomputed, gives the same
forecasts rotated and translated, for PINCoDE (both layouts, with and without history) and every
learned baseline; and the site orientation ``phi`` (``pincode.core.frame``) behind it.

Each case also checks the converse: with ``phi`` zeroed the forecasts do move with the frame, so the
models' frame-dependent inputs matter here (random weights, no zero-initialised heads) and the test
could fail.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from pincode.baselines.registry import LEARNED, build_learned
from pincode.baselines.spec import NetSpec
from pincode.core.angles import wrap_angle
from pincode.core.frame import site_orientation
from pincode.core.stats import NormStats
from pincode.data.stats import stats_from_rows
from pincode.model.artifact import CONFIG, load_artifact, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.train.frame import train_rows, training_stats
from pincode.train.metrics import displacement
from tests.model.synthetic import fleet, write_dataset

PHI_TRUE = 0.3
"""The synthetic site's aisle direction [rad]."""
CENTRE, SHIFT = (17.0, -4.0), (-35.0, 12.0)
"""The rotation's centre and the translation after it [m]."""
ALPHAS = (2.1, -0.7, 4.4)
"""Rotations [rad]: none a multiple of a quarter turn, one beyond pi."""
HISTORY_S, HORIZON_S = 8, 20
POS_TOL_M, HEADING_TOL_RAD = 2e-4, 2e-4
MOVED_M = 1e-2
"""With phi zeroed the forecasts must move by more than this [m] somewhere."""


def rigid(x: torch.Tensor, alpha: float) -> torch.Tensor:
    """``(..., >= 3)`` rows ``x, y, theta, ...`` rotated by ``alpha`` about :data:`CENTRE`, then shifted
    by :data:`SHIFT`; headings turn by ``alpha`` (wrapped); other columns (``v, omega``) are kept."""
    c, s = math.cos(alpha), math.sin(alpha)
    dx, dy = x[..., 0] - CENTRE[0], x[..., 1] - CENTRE[1]
    moved = torch.stack(
        (
            CENTRE[0] + SHIFT[0] + c * dx - s * dy,
            CENTRE[1] + SHIFT[1] + s * dx + c * dy,
            wrap_angle(x[..., 2] + alpha),
        ),
        dim=-1,
    )
    return torch.cat((moved.to(x.dtype), x[..., 3:]), dim=-1)


def site_rows(n: int = 4000, seed: int = 0) -> np.ndarray:
    """``(n, 5)`` train samples of a grid site whose aisles run along ``PHI_TRUE + k pi/2``, travelled
    unequally (so the mean direction of travel picks the quarter)."""
    g = np.random.default_rng(seed)
    k = g.choice(4, n, p=[0.4, 0.3, 0.2, 0.1])
    theta = wrap_angle(PHI_TRUE + k * math.pi / 2 + g.normal(0, 0.05, n))
    v = g.uniform(0, 1.5, n) * (g.random(n) > 0.2)
    return np.stack((g.uniform(0, 60, n), g.uniform(0, 40, n), theta, v, g.normal(0, 0.2, n)), axis=-1)


def both_stats(alpha: float) -> tuple[NormStats, NormStats]:
    """The stats of :func:`site_rows` and of the same rows moved by :func:`rigid`."""
    rows = site_rows()
    moved = rigid(torch.from_numpy(rows), alpha).numpy()
    return stats_from_rows(rows), stats_from_rows(moved)


def windows(seed: int = 0):
    """``initial (B, R, 3)``, ``controls (B, R, T, 2)``, ``history (B, R, Hh, 5)`` and ``truth (B, R, T, 3)``."""
    poses, controls = fleet(4, 3, HISTORY_S + HORIZON_S, seed)
    history = torch.cat((poses, controls), dim=-1)[:, :, :HISTORY_S].clone()
    history[0, 1, 3] = float("nan")  # a second not logged
    truth = poses[:, :, HISTORY_S:]
    return truth[:, :, 0], controls[:, :, HISTORY_S:], history, truth


def perturb(model: torch.nn.Module, seed: int = 1, std: float = 0.2) -> torch.nn.Module:
    """Every weight moved by ``N(0, std)``: no zero head, every input read."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(std * torch.randn(p.shape, generator=g))
    return model


def frame_error(pred_moved: torch.Tensor, pred: torch.Tensor, alpha: float) -> tuple[float, float]:
    """Largest position [m] and heading [rad] difference between ``pred_moved`` and ``rigid(pred)``."""
    expected = rigid(pred.double(), alpha)
    pos = float((pred_moved.double()[..., :2] - expected[..., :2]).abs().max())
    heading = float(wrap_angle(pred_moved.double()[..., 2] - expected[..., 2]).abs().max())
    return pos, heading


def ade(pred: torch.Tensor, truth: torch.Tensor) -> float:
    """ADE [m] over ``t >= 1``."""
    return float(displacement(pred, truth)[:, :, 1:].mean())


PER_ROBOT = dict(
    layout="per_robot",
    n_robots=3,
    latent_per_robot=4,
    ae_skip=True,
    ae_hidden=16,
    ae_layers=2,
    field_hidden=16,
    field_hidden_layers=2,
    unicycle_prior=True,
    field_inputs="latent_controls",
    step_s=0.5,
    solver="fixed_rk4",
)
JOINT = dict(layout="joint", n_robots=3, ae_hidden=16, ae_layers=3, field_hidden=16, field_hidden_layers=2, step_s=0.5)
MODELS = {
    "per_robot": PER_ROBOT,
    "per_robot_torchcde": {**PER_ROBOT, "solver": "torchcde"},
    "per_robot_interaction": {**PER_ROBOT, "interaction": True, "interaction_features": 4},
    "per_robot_history": {
        **PER_ROBOT,
        "history_s": HISTORY_S,
        "history_hidden": 8,
        "history_features": 4,
        "history_correction": True,
        "history_calibration": True,
    },
    # the start in the site's frame, the reader and the idle channel: each reads the map only through the stats
    "per_robot_site_position": {**PER_ROBOT, "site_position": True, "reference_reader": 4, "idle_channel": True},
    # the after-plan head's drift turns with the predicted heading (the controls rest for the last half)
    "per_robot_after_plan_head": {**PER_ROBOT, "site_position": True, "idle_channel": True, "after_plan_head": 4},
    "joint": JOINT,
    "joint_prior": {**JOINT, "latent_per_robot": 4, "ae_skip": True, "joint_unicycle_prior": True},
}


def pincode_pair(config: ModelConfig, stats: NormStats, stats_moved: NormStats) -> tuple[PINCoDE, PINCoDE]:
    """The same randomly initialised weights with the stats of the lake and of the moved lake."""
    torch.manual_seed(0)
    model = perturb(PINCoDE(config, stats)).eval()
    moved = PINCoDE(config, stats_moved).eval()
    moved.load_state_dict(model.state_dict())
    return model, moved


@pytest.mark.parametrize("alpha", ALPHAS)
def test_the_site_orientation_turns_with_the_lake_and_the_other_stats_follow(alpha):
    stats, moved = both_stats(alpha)
    assert stats.phi == pytest.approx(PHI_TRUE, abs=0.01)  # the aisles, the quarter most travelled
    assert abs(wrap_angle(moved.phi - stats.phi - alpha)) < 1e-9  # mod 2 pi, not only mod pi/2
    c, s = math.cos(alpha), math.sin(alpha)
    dx, dy = stats.x_mean - CENTRE[0], stats.y_mean - CENTRE[1]
    assert moved.x_mean == pytest.approx(CENTRE[0] + SHIFT[0] + c * dx - s * dy, abs=1e-9)
    assert moved.y_mean == pytest.approx(CENTRE[1] + SHIFT[1] + s * dx + c * dy, abs=1e-9)
    for name in ("pos_std", "v_std", "omega_std"):
        assert getattr(moved, name) == pytest.approx(getattr(stats, name), rel=1e-9)


def test_the_site_orientation_ignores_standing_robots_and_is_zero_without_motion():
    rows = site_rows()
    standing = np.stack((rows[:, 2] + 0.6, np.zeros(len(rows))), axis=-1)  # other headings, v = 0
    theta = np.concatenate((rows[:, 2], standing[:, 0]))
    v = np.concatenate((rows[:, 3], standing[:, 1]))
    assert site_orientation(theta, v) == pytest.approx(site_orientation(rows[:, 2], rows[:, 3]), abs=1e-12)
    assert site_orientation(rows[:, 2], np.zeros(len(rows))) == 0.0


@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("case", sorted(MODELS))
def test_pincode_forecasts_turn_with_the_lake(case, alpha):
    config = ModelConfig(**MODELS[case])
    stats, stats_moved = both_stats(alpha)
    initial, controls, history, truth = windows()
    if config.uses_after_plan_head:
        controls = controls.clone()
        controls[:, :, HORIZON_S // 2 :] = 0.0  # the plans end half-way: the head drifts the rest
    extra = {"history": history} if config.uses_history else {}
    extra_moved = {"history": rigid(history, alpha)} if config.uses_history else {}
    model, moved = pincode_pair(config, stats, stats_moved)
    with torch.no_grad():
        pred = model.forecast(initial, controls, 1.0, **extra)
        pred_moved = moved.forecast(rigid(initial, alpha), controls, 1.0, **extra_moved)
    pos, heading = frame_error(pred_moved, pred, alpha)
    assert pos < POS_TOL_M and heading < HEADING_TOL_RAD, (pos, heading)
    assert ade(pred_moved, rigid(truth, alpha)) == pytest.approx(ade(pred, truth), abs=1e-5)
    # the converse: the map's frame (phi = 0 for both lakes) is not the site's, and it shows
    zeroed, zeroed_moved = pincode_pair(
        config, dataclasses.replace(stats, phi=0.0), dataclasses.replace(stats_moved, phi=0.0)
    )
    with torch.no_grad():
        a = zeroed.forecast(initial, controls, 1.0, **extra)
        b = zeroed_moved.forecast(rigid(initial, alpha), controls, 1.0, **extra_moved)
    assert frame_error(b, a, alpha)[0] > MOVED_M


BASELINES = [
    (name, layout, residual)
    for name in LEARNED
    for layout in ("per_robot", "joint")
    for residual in ("increments", "unicycle")
]


def baseline_pair(name, layout, residual, stats, stats_moved):
    spec = NetSpec(
        name=name,
        width=16,
        layers=3 if name == "tcn" else 2,
        heads=4,
        layout=layout,
        residual=residual,
        robots=3 if layout == "joint" else 0,
        scales=stats,
    )
    torch.manual_seed(0)
    model = perturb(build_learned(spec)).eval()
    moved = build_learned(dataclasses.replace(spec, scales=stats_moved)).eval()
    moved.load_state_dict(model.state_dict())
    return model, moved


@pytest.mark.parametrize("alpha", ALPHAS[:2])
@pytest.mark.parametrize(("name", "layout", "residual"), BASELINES)
def test_learned_baseline_forecasts_turn_with_the_lake(name, layout, residual, alpha):
    stats, stats_moved = both_stats(alpha)
    initial, controls, _, truth = windows()
    model, moved = baseline_pair(name, layout, residual, stats, stats_moved)
    with torch.no_grad():
        pred = model.forecast(initial, controls, 1.0)
        pred_moved = moved.forecast(rigid(initial, alpha), controls, 1.0)
    pos, heading = frame_error(pred_moved, pred, alpha)
    assert pos < POS_TOL_M and heading < HEADING_TOL_RAD, (pos, heading)
    assert ade(pred_moved, rigid(truth, alpha)) == pytest.approx(ade(pred, truth), abs=1e-5)
    zeroed, zeroed_moved = baseline_pair(
        name, layout, residual, dataclasses.replace(stats, phi=0.0), dataclasses.replace(stats_moved, phi=0.0)
    )
    with torch.no_grad():
        a = zeroed.forecast(initial, controls, 1.0)
        b = zeroed_moved.forecast(rigid(initial, alpha), controls, 1.0)
    assert frame_error(b, a, alpha)[0] > MOVED_M


def test_an_artifact_keeps_phi_and_one_saved_before_it_loads_with_phi_zero(tmp_path):
    config = ModelConfig(**JOINT)
    stats = dataclasses.replace(both_stats(1.0)[0], phi=0.4)
    model = perturb(PINCoDE(config, stats)).eval()
    folder = save_artifact(model, tmp_path / "model")
    assert load_artifact(folder).stats == stats
    document = json.loads((folder / CONFIG).read_text())
    del document["stats"]["phi"]  # what an artifact written before phi existed holds
    (folder / CONFIG).write_text(json.dumps(document))
    old = load_artifact(folder)
    assert old.stats == dataclasses.replace(stats, phi=0.0)
    initial, controls, _, _ = windows()
    reference = PINCoDE(config, dataclasses.replace(stats, phi=0.0)).eval()
    reference.load_state_dict(model.state_dict())
    with torch.no_grad():
        assert torch.equal(old.forecast(initial, controls, 1.0), reference.forecast(initial, controls, 1.0))
    spec = NetSpec(name="gru", width=8, scales=stats).to_dict()
    del spec["scales"]["phi"]
    assert NetSpec.from_dict(spec).scales.phi == 0.0


def test_training_stats_estimate_phi_for_a_dataset_built_before_it(tmp_path):
    from pincode.data.loader import open_dataset

    folder = write_dataset(tmp_path / "ds", n_train=6, n_val=2, n_robots=3, window_s=10)
    dataset = open_dataset(folder)
    assert "phi" not in dataset.manifest["stats"] and dataset.stats.phi == 0.0
    train = np.asarray(dataset.series[: 6 * 3 * 11])  # the train windows' rows, slot after slot
    assert train_rows(dataset.offsets("train"), 10).tolist() == [[0, 6 * 3 * 11]]
    stats = training_stats(dataset)
    assert stats.phi == pytest.approx(site_orientation(train[:, 2], train[:, 3]), abs=1e-12)
    assert stats.phi != 0.0
    assert dataclasses.replace(stats, phi=0.0) == dataset.stats
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["stats"]["phi"] = 0.25  # a dataset built since: its own phi is used
    (folder / "manifest.json").write_text(json.dumps(manifest))
    assert training_stats(open_dataset(folder)).phi == 0.25


def test_train_rows_merge_overlapping_windows_and_keep_gaps():
    offsets = np.array([[0, 100], [5, 200], [300, 105]])
    assert train_rows(offsets, 9).tolist() == [[0, 15], [100, 115], [200, 210], [300, 310]]


def test_the_plain_torchcde_reference_reads_the_site_frame_as_the_joint_model_does():
    from pincode.bench.torchcde_reference import TorchcdeReference

    config = ModelConfig(**{**JOINT, "solver": "torchcde"})
    stats = both_stats(2.1)[1]
    assert stats.phi != 0.0
    torch.manual_seed(0)
    model = perturb(PINCoDE(config, stats)).eval()
    initial, controls, _, _ = windows()
    with torch.no_grad():
        ours, theirs = model.forecast(initial, controls, 1.0), TorchcdeReference(model).forecast(initial, controls, 1.0)
    assert float((ours[..., :2] - theirs[..., :2]).abs().max()) < 1e-4
    assert float(wrap_angle(ours[..., 2] - theirs[..., 2]).abs().max()) < 1e-4
