"""The fleet evaluation (Table III), plan-derived controls on dataset windows, fine-tuning on spatial chunks."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch
from eval_fleet import write_fake_dataset

from pincode.baselines.registry import analytic_baseline
from pincode.cli import main
from pincode.data.batch import WindowBatch
from pincode.data.grouping import balanced_groups
from pincode.eval.config import EvalConfig
from pincode.eval.metrics import position_error
from pincode.forecast.fleet import evaluate_fleet
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.train.config import Schedule, TrainConfig
from pincode.train.finetune import SpatialChunks, finetune_fleet
from pincode.train.stage_config import StageConfig

ROBOTS, WINDOW = 7, 20
START = pd.Timestamp("2026-01-05 08:00:00", tz="UTC")
STATS = {"x_mean": 20.0, "y_mean": 10.0, "pos_std": 8.0, "v_std": 0.5, "omega_std": 0.3}


def _straight_batches(n_windows, seed, robots=ROBOTS):
    """Robots driving straight at constant speed (some standing); controls are the true (v, 0)."""
    g = torch.Generator().manual_seed(seed)
    p0 = torch.rand(n_windows, robots, 3, generator=g) * torch.tensor([40.0, 20.0, 6.0]) - torch.tensor([0, 0, 3.0])
    v = torch.rand(n_windows, robots, generator=g) * (torch.rand(n_windows, robots, generator=g) < 0.6)
    t = torch.arange(WINDOW + 1, dtype=torch.float32)
    poses = p0[:, :, None, :].repeat(1, 1, WINDOW + 1, 1)
    poses[..., 0] += v[..., None] * t * torch.cos(p0[..., 2:3])
    poses[..., 1] += v[..., None] * t * torch.sin(p0[..., 2:3])
    controls = torch.stack([v[..., None].expand(-1, -1, WINDOW + 1), torch.zeros(n_windows, robots, WINDOW + 1)], -1)
    return [WindowBatch(poses, controls.contiguous(), torch.arange(n_windows))]


def _fleet_dataset(tmp_path, with_plans=True):
    train, val = _straight_batches(6, 1), _straight_batches(5, 2)
    root = write_fake_dataset(tmp_path / "fleet", train, val, dataset_id="fleet-ds")
    rows, plans = [], []
    for split, batches, first in (("train", train, 0), ("val", val, 6)):
        poses, speed = batches[0].poses, batches[0].controls[..., 0, 0]
        for b in range(poses.shape[0]):
            wid, start = first + b, START + pd.Timedelta(minutes=10 * (first + b))
            ids = [f"w{wid}r{r}" for r in range(ROBOTS)]
            rows.append({"window_id": wid, "split": split, "start_ts": start, "robot_ids": ids})
            for r, robot in enumerate(ids):  # the plan: the same straight line, from 10 s before to 10 s after
                x0, y0, th = poses[b, r, 0].tolist()
                for k in (-10, WINDOW + 10):
                    x, y = x0 + float(speed[b, r]) * k * np.cos(th), y0 + float(speed[b, r]) * k * np.sin(th)
                    plans.append(
                        {
                            "robot_id": robot,
                            "task_id": wid,
                            "waypoint": k,
                            "x": x,
                            "y": y,
                            "theta": th,
                            "planned_ts": start + pd.Timedelta(seconds=k),
                            "kind": "carry",
                        }
                    )
    pd.DataFrame(rows).to_parquet(root / "index.parquet")
    plan_dir = tmp_path / "sim" / "plans"
    plan_dir.mkdir(parents=True)
    if with_plans:
        pd.DataFrame(plans).to_parquet(plan_dir / "plans_2026-01-05.parquet")
    return root, plan_dir


def _model(layout, n_robots=3):
    torch.manual_seed(0)
    return PINCoDE(
        ModelConfig(
            layout=layout,
            n_robots=n_robots,
            latent_per_robot=2,
            ae_hidden=8,
            ae_layers=2,
            field_hidden=8,
            field_hidden_layers=1,
        ),
        STATS,
    )


def test_fleet_evaluation_groups_joint_models_and_maps_windows_to_plans(tmp_path):
    root, plans = _fleet_dataset(tmp_path)
    joint, per_robot = _model("joint"), _model("per_robot")
    models = {"pincode_joint": joint, "pincode_per_robot": per_robot, "unicycle": analytic_baseline("unicycle")}
    result = evaluate_fleet(models, root, (5, WINDOW), config=EvalConfig(batch_size=2), plans_dir=plans)
    logged = result.logged
    assert logged.windows == 5 and logged.robots == ROBOTS
    assert result.group_size == 3 and result.groups_per_window == 3  # 7 robots: groups of 3, 2 + 1 passenger, 2 + 1

    # the joint model's score is the one of grouping every window by hand and keeping each robot's primary slot
    val = _straight_batches(5, 2)[0]
    errors = []
    for b in range(5):
        grouping = balanced_groups(val.poses[b, :, 0, :2].numpy(), 3)
        members = torch.as_tensor(grouping.members)
        with torch.no_grad():
            pred = joint.forecast(val.poses[b, members, 0], val.controls[b, members], 1.0)
        floor = torch.as_tensor(grouping.scatter(pred.numpy()))
        errors.append(position_error(floor[None], val.poses[b : b + 1]))
    expected = torch.cat(errors)[:, :, 1 : WINDOW + 1].mean().item()
    assert logged.models["pincode_joint"].metrics[WINDOW].ade_m == pytest.approx(expected, rel=1e-5)

    # logged controls are the truth's: the unicycle is exact; so is it from the plan read at constant rates,
    # which only holds if every window's robots were matched to their own plans at the right times
    assert logged.models["unicycle"].metrics[WINDOW].ade_m < 1e-4
    assert result.planned["plan_constant"].models["unicycle"].metrics[WINDOW].ade_m < 1e-3
    rest = result.planned["plan_rest"].models["unicycle"].metrics[WINDOW]
    assert 1e-3 < rest.ade_m < 5.0  # rest to rest ramps up and down: a different speed profile
    moving = float((val.controls[..., 0, 0] > 0).float().mean())
    assert result.plan_coverage["plan_constant"] == pytest.approx(moving)
    assert 0 < result.plan_coverage["plan_rest"] <= moving  # slow legs: rest to rest waits, then moves after the window
    doc = result.to_json()
    moving = logged.models["unicycle"].metrics[5].moving
    assert doc["moving_fraction"]["5"] == pytest.approx(moving / (5 * ROBOTS))
    assert set(doc["planned"]) == {"plan_rest", "plan_constant"}


def test_a_window_without_plans_stands(tmp_path):
    root, plans = _fleet_dataset(tmp_path, with_plans=False)
    pd.DataFrame(
        {
            "robot_id": ["nobody", "nobody"],
            "x": [0.0, 1.0],
            "y": [0.0, 0.0],
            "theta": [0.0, 0.0],
            "planned_ts": [START, START + pd.Timedelta(seconds=5)],
        }
    ).to_parquet(plans / "plans_2026-01-05.parquet")
    result = evaluate_fleet({"unicycle": analytic_baseline("unicycle")}, root, (WINDOW,), plans_dir=plans)
    assert result.plan_coverage == {"plan_rest": 0.0, "plan_constant": 0.0}
    standing = result.planned["plan_constant"].models["unicycle"].metrics[WINDOW]
    truth = _straight_batches(5, 2)[0].poses
    stand_still = (truth[:, :, 1:, :2] - truth[:, :, :1, :2]).norm(dim=-1).mean().item()
    assert standing.ade_m == pytest.approx(stand_still, rel=1e-5)  # no plan: every robot stands where it is


def test_spatial_chunks_cover_every_robot_of_every_window(tmp_path):
    root, _ = _fleet_dataset(tmp_path)
    chunks = SpatialChunks(root, 3)
    assert chunks.groups == 3 and chunks.top_n == 3 and chunks.n_windows("train") == 18
    batch = chunks.take("train", np.arange(18), WINDOW)
    assert tuple(batch.poses.shape) == (18, 3, WINDOW + 1, 3)
    truth = _straight_batches(6, 1)[0].poses
    for w in range(6):
        got = batch.poses[3 * w : 3 * w + 3, :, 0].reshape(-1, 3)
        starts = {tuple(np.round(p, 4)) for p in truth[w, :, 0].numpy()}
        assert {tuple(np.round(p, 4)) for p in got.numpy()} == starts  # every robot, nothing from other windows
    with pytest.raises(Exception, match="groups of 8"):
        SpatialChunks(root, 8)


def test_finetune_trains_the_shared_weights_on_chunks_and_the_cli_reports_table_iii(tmp_path, capsys):
    root, plans = _fleet_dataset(tmp_path)
    init = save_artifact(_model("joint"), tmp_path / "run" / "cde_60" / "model")
    config = StageConfig(
        train=TrainConfig(cde=Schedule(batch_size=4, max_steps=3, epochs=1), eval_every=2, eval_windows=6, threads=1)
    )
    result = finetune_fleet(root, init, config, tmp_path / "ft", horizon_s=10)
    assert result.stage == "finetune_10" and result.steps == 3 and "ade_m@10" in result.metrics
    tuned, before = load_artifact(result.artifact), load_artifact(init)
    assert tuned.config == before.config
    changed = [
        k for k, v in tuned.vector_field.state_dict().items() if not torch.equal(v, before.vector_field.state_dict()[k])
    ]
    assert changed  # the vector field moved ...
    assert all(
        torch.equal(v, before.autoencoder.state_dict()[k]) for k, v in tuned.autoencoder.state_dict().items()
    )  # ... the AE did not

    ten = write_fake_dataset(
        tmp_path / "ten", _straight_batches(4, 3, 3), _straight_batches(3, 4, 3), dataset_id="ten-ds"
    )
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "evaluate",
                "--split",
                "val",
                "--model",
                str(tmp_path / "run"),
                "--dataset",
                str(ten),
                "--baselines",
                "unicycle",
                "--horizons",
                "5,10",
                "--fleet-dataset",
                str(root),
                "--finetuned",
                str(tmp_path / "ft"),
                "--plans",
                str(plans),
                "--profile",
                str(_profile(tmp_path)),
                "--json",
                str(tmp_path / "e.json"),
                "--report",
                str(tmp_path / "rep"),
                "--quiet",
            ]
        )
        raise SystemExit(0)
    assert exc.value.code == 0, capsys.readouterr().err
    doc = json.loads((tmp_path / "e.json").read_text())
    fleet = doc["fleet"]
    assert fleet["robots"] == ROBOTS and set(fleet["models"]) == {
        "pincode_joint",
        "pincode_joint_finetuned",
        "unicycle",
    }
    assert set(fleet["planned"]["plan_rest"]["models"]) == {"pincode_joint", "pincode_joint_finetuned", "unicycle"}
    table = (tmp_path / "rep" / "table_fleet.md").read_text()
    assert "7 zero-shot @10s" in table and "pincode_joint" in table and "moving robots" in table
    assert "plan_rest" in (tmp_path / "rep" / "table_plans.md").read_text()
    assert "Table III" in (tmp_path / "rep" / "report.md").read_text()


def _profile(tmp_path):
    """A profile whose [model] matches the tiny joint model and whose horizons fit 20 s windows."""
    path = tmp_path / "tiny.toml"
    path.write_text(
        '[model]\nlayout = "joint"\n[evaluate]\nhorizons_s = [5, 10]\ncurriculum_horizons_s = []\nthreads = 1\n'
    )
    return path


def test_train_finetune_cli_writes_its_stage_and_json(tmp_path):
    from click.testing import CliRunner

    from pincode.cli.train import command

    root, _ = _fleet_dataset(tmp_path)
    init = save_artifact(_model("joint"), tmp_path / "run" / "cde_60" / "model")
    profile = tmp_path / "tiny.toml"
    profile.write_text(
        "[train]\neval_every = 2\neval_windows = 6\nthreads = 1\n[train.cde]\nbatch_size = 4\nepochs = 1\n"
    )
    done = CliRunner().invoke(
        command,
        [
            "finetune",
            "--dataset",
            str(root),
            "--init",
            str(init),
            "--out",
            str(tmp_path / "ft"),
            "--profile",
            str(profile),
            "--horizon",
            "10",
            "--max-steps",
            "2",
            "--quiet",
            "--json",
            str(tmp_path / "ft.json"),
        ],
    )
    assert done.exit_code == 0, done.output
    result = json.loads((tmp_path / "ft.json").read_text())
    assert result["stage"] == "finetune_10" and result["steps"] == 2
    assert load_artifact(result["artifact"]).config.layout == "joint"
    assert "finetune_10: 2 steps" in done.output
