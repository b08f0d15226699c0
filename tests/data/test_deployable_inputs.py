"""Known-at-t0 inputs: plans issued after a window's start never reach it; the causal start and history
depend on no record after the start, bit for bit (the spline's do: the look-ahead is measured here).

A small simulated fleet goes through the real ingest (poses and plans) and the real dataset build;
each test then changes the lake after one window's start and builds the dataset again.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import shutil

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
import torch

from pincode.data.build import build_dataset
from pincode.data.config import DatasetConfig
from pincode.data.loader import open_dataset
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.plans import SCHEMA as PLAN_SCHEMA
from pincode.lake.plans import ingest_plans
from pincode.sim import SimConfig, simulate

CONFIG = DatasetConfig(top_n=3, history_s=120, test_fraction=0.34)
H = 60


@pytest.fixture(scope="module")
def fleet_lake(tmp_path_factory):
    root = tmp_path_factory.mktemp("deployable")
    simulate(SimConfig(robots=5, days=3, seed=11, workers=1), root / "sim")
    ingest(root / "sim" / "poses", root / "lake", IngestConfig())
    ingest_plans(root / "sim" / "plans", root / "lake")
    return root / "lake"


@pytest.fixture(scope="module")
def base(fleet_lake, tmp_path_factory):
    return open_dataset(build_dataset(fleet_lake, tmp_path_factory.mktemp("ds"), CONFIG).path)


def _slot(ds, split: str, start_s: int, robot: str) -> tuple[int, int]:
    starts, ids = ds.slots(split)
    for i in np.flatnonzero(starts == start_s):
        row = list(ids[i])
        if robot in row:
            return int(i), row.index(robot)
    raise AssertionError(f"no window of {split} starts at {start_s} with {robot}")


def _moving_slot(ds, split: str) -> tuple[int, int, int, str]:
    """A window and slot whose robot has a known plan ahead and moves in the first minute."""
    starts, ids = ds.slots(split)
    for i in range(0, ds.n_windows(split), 37):
        batch = ds.take(split, np.array([i]), H, inputs="known")
        for j in range(ds.top_n):
            travel = float(np.abs(batch.controls[0, j, :, 0]).sum())
            if batch.plan_coverage[0, j] > 0.5 and travel > 10.0:
                return i, j, int(starts[i]), str(ids[i, j])
    raise AssertionError("no moving window with a known plan")


def test_a_plan_part_issued_one_second_after_the_start_does_not_reach_the_window(base, fleet_lake, tmp_path):
    i, j, t0, robot = _moving_slot(base, "test")
    lake = tmp_path / "lake"
    shutil.copytree(fleet_lake, lake)
    # a re-plan issued at t0 + 1 s that sends the robot 30 m away: known from t0 + 1 on, never at t0
    day = dt.datetime.fromtimestamp(t0, dt.timezone.utc).date()
    pose = base.take("test", np.array([i]), H, inputs="known").poses[0, j, 0].numpy().astype(np.float64)
    planted = pd.DataFrame(
        {
            "robot_id": [robot] * 2,
            "task_id": [999, 999],
            "waypoint": [0, 1],
            "x": [pose[0] + 30.0, pose[0] + 30.0],
            "y": [pose[1], pose[1] + 10.0],
            "theta": [0.0, np.pi / 2],
            "planned_ts": pd.to_datetime([t0 + 25, t0 + 40], unit="s", utc=True).as_unit("us"),
            "issued_ts": pd.to_datetime([t0 + 1, t0 + 1], unit="s", utc=True).as_unit("us"),
            "kind": ["fetch", "fetch"],
            "source_file": ["planted"] * 2,
        }
    )
    pq.write_table(
        pa.Table.from_pandas(planted, schema=PLAN_SCHEMA, preserve_index=False),
        lake / "plans" / f"date={day.isoformat()}" / "part-planted.parquet",
    )
    other = open_dataset(build_dataset(lake, tmp_path / "ds", CONFIG).path)
    assert other.id != base.id, "the plans are part of the dataset id"
    before = base.take("test", np.array([i]), H, inputs="known")
    after = other.take("test", np.array([_slot(other, "test", t0, robot)[0]]), H, inputs="known")
    k = _slot(other, "test", t0, robot)[1]
    assert np.array_equal(before.controls[0, j].numpy(), after.controls[0, k].numpy())
    assert before.plan_coverage[0, j] == after.plan_coverage[0, k]
    # ten seconds later the re-plan is known and changes the references (the plant is real)
    later = [(s, r) for s, r in zip(*other.slots("test")) if s == t0 + 10 and robot in list(r)]
    assert later, "the next window keeps the robot"
    wi, wk = _slot(other, "test", t0 + 10, robot)
    bi, bk = _slot(base, "test", t0 + 10, robot)
    moved = other.take("test", np.array([wi]), H, inputs="known").controls[0, wk]
    unmoved = base.take("test", np.array([bi]), H, inputs="known").controls[0, bk]
    assert not np.allclose(moved.numpy(), unmoved.numpy(), atol=1e-3)


def test_records_after_the_start_change_neither_the_causal_start_nor_the_history(base, fleet_lake, tmp_path):
    i, j, t0, robot = _moving_slot(base, "val")
    lake = tmp_path / "lake"
    shutil.copytree(fleet_lake, lake)
    day = dt.datetime.fromtimestamp(t0, dt.timezone.utc).date()
    part = lake / "poses" / f"date={day.isoformat()}" / "part-0.parquet"
    table = pq.read_table(part)
    after_t0 = pc.and_(
        pc.equal(table["robot_id"], robot),
        pc.greater(pc.cast(table["ts"], pa.int64()), pa.scalar(t0 * 1_000_000, pa.int64())),
    )
    assert pc.sum(pc.cast(after_t0, pa.int64())).as_py() > 100
    x = pc.if_else(after_t0, pc.add(table["x"], 0.5), table["x"])
    pq.write_table(table.set_column(table.schema.get_field_index("x"), "x", x), part)
    other = open_dataset(build_dataset(lake, tmp_path / "ds", CONFIG).path)
    assert other.id != base.id
    k_i, k_j = _slot(other, "val", t0, robot)
    hist = CONFIG.history_s
    known = (base.take("val", np.array([i]), H, hist, "known"), other.take("val", np.array([k_i]), H, hist, "known"))
    assert np.array_equal(known[0].poses[0, j, 0].numpy(), known[1].poses[0, k_j, 0].numpy())
    assert np.array_equal(known[0].history[0, j].numpy(), known[1].history[0, k_j].numpy(), equal_nan=True)
    assert np.array_equal(known[0].controls[0, j, 0].numpy(), known[1].controls[0, k_j, 0].numpy())
    # the truth after the start did move, and the spline's start and last history samples moved with it:
    # that is the look-ahead the causal inputs remove
    logged = (base.take("val", np.array([i]), H, hist), other.take("val", np.array([k_i]), H, hist))
    shift = logged[1].poses[0, k_j, 1:, 0] - logged[0].poses[0, j, 1:, 0]
    assert float(shift[10:].mean()) == pytest.approx(0.5, abs=0.05)
    spline_start = abs(float(logged[1].poses[0, k_j, 0, 0] - logged[0].poses[0, j, 0, 0]))
    spline_last = abs(float(logged[1].history[0, k_j, -1, 0] - logged[0].history[0, j, -1, 0]))
    assert spline_start > 1e-3 and spline_last > 1e-4


def test_the_causal_start_is_the_newest_record_advanced_on_its_odometry(base, fleet_lake):
    starts, ids = base.slots("train")
    i = base.n_windows("train") // 2
    batch = base.take("train", np.array([i]), H, inputs="known")
    t0 = int(starts[i])
    day = dt.datetime.fromtimestamp(t0, dt.timezone.utc).date()
    raw = pq.read_table(fleet_lake / "poses" / f"date={day.isoformat()}" / "part-0.parquet").to_pandas()
    for j, robot in enumerate(ids[i]):
        mine = raw[raw["robot_id"] == robot]
        ts = (mine["ts"] - pd.Timestamp(0, tz="UTC")).dt.total_seconds().to_numpy()
        k = int(np.searchsorted(ts, t0, side="right")) - 1
        rec = mine.iloc[k]
        dt_s = t0 - ts[k]
        assert 0 <= dt_s <= CONFIG.max_gap_s
        # independent arc: integrate the record's rates in 1000 small steps
        x, y, th = rec["x"], rec["y"], rec["theta"]
        for _ in range(1000):
            x += rec["v"] * np.cos(th) * dt_s / 1000
            y += rec["v"] * np.sin(th) * dt_s / 1000
            th += rec["omega"] * dt_s / 1000
        got = batch.poses[0, j, 0].numpy()
        assert got[:2] == pytest.approx([x, y], abs=2e-3)
        assert np.isclose(np.cos(got[2] - th), 1.0, atol=1e-5)
        assert batch.controls[0, j, 0].numpy() == pytest.approx([rec["v"], rec["omega"]], abs=1e-5)


def test_a_live_forecast_from_the_lake_reads_what_the_dataset_window_reads(base, fleet_lake):
    """``pincode forecast --lake --at T`` (known inputs) and a dataset window starting at T see the same
    start, history, references and plan coverage: the product is evaluated on what it serves."""
    from pincode.core.arcs import propagate
    from pincode.forecast.live import read_live_inputs
    from pincode.lake.views import open_lake

    i, _, t0, _ = _moving_slot(base, "test")
    batch = base.take("test", np.array([i]), H, CONFIG.history_s, "known")
    robots = [str(r) for r in base.slots("test")[1][i]]
    con = open_lake(fleet_lake)
    try:
        at = pd.Timestamp(t0, unit="s", tz="UTC")
        live = read_live_inputs(con, fleet_lake, at, robots, H, CONFIG.history_s, CONFIG.max_gap_s, base.plan_reading)
    finally:
        con.close()
    ts = (live.initial["ts"] - pd.Timestamp(0, tz="UTC")).dt.total_seconds().to_numpy()
    rates = live.initial[["v", "omega"]].to_numpy()
    start = propagate(live.initial[["x", "y", "theta"]].to_numpy(), rates, t0 - ts)
    assert np.allclose(start[:, :2], batch.poses[0, :, 0, :2].numpy(), atol=1e-4)
    assert np.allclose(live.coverage, batch.plan_coverage[0].numpy(), atol=1e-6)
    # the plan situation the operator is told is the class the deployable evaluation scores the robot in
    from pincode.eval.plan_situation import PLAN_SITUATIONS, plan_ahead_s, plan_situations

    classes = plan_situations(plan_ahead_s(batch.plan_coverage[0].numpy(), H), batch.controls[0, :, 0, 0].numpy(), H)
    assert live.situations(H) == [PLAN_SITUATIONS[k] for k in classes]
    # the plan context the request carries (plan_kind, plan_end_s) is the window's, kinds from the lake's plans
    from pincode.forecast.plan_columns import request_plan_context

    context = request_plan_context(live.initial, np.array(robots))
    np.testing.assert_allclose(context, batch.plan_context[0].numpy(), atol=1e-6)
    assert live.initial["plan_kind"].notna().any()
    for j, robot in enumerate(robots):
        mine = live.controls[live.controls["robot_id"] == robot].sort_values("step")
        assert np.allclose(mine[["v", "omega"]].to_numpy(), batch.controls[0, j].numpy(), atol=1e-5)
        past = live.history[live.history["robot_id"] == robot]
        want = batch.history[0, j].numpy()
        got = np.full_like(want, np.nan)
        got[past["step"].to_numpy() + CONFIG.history_s] = past[["x", "y", "theta", "v", "omega"]].to_numpy()
        assert np.allclose(got, want, atol=1e-4, equal_nan=True)


def test_the_plan_reading_is_fitted_on_train_days_and_beats_the_plain_one_there(base):
    """``plan_reading.json``: the (lag, slowest run, anchor) grid point with the lowest unicycle ADE on the
    train days' known references; stored at the build, read by every known batch; a stored fit of an
    older reading is refitted, not read with the new one."""
    import json

    from pincode.data.plan_reading import PLAN_READING, READING_VERSION, load_or_fit_plan_reading

    path = base.path / PLAN_READING
    doc = json.loads(path.read_text())
    assert doc["split"] == "train" and doc["dataset"] == base.id and doc["version"] == READING_VERSION
    best = min(g["ade_m"] for g in doc["grid"])
    plain = next(
        g["ade_m"]
        for g in doc["grid"]
        if g["lag_s"] == 0.0 and abs(g["max_stretch"] - 1 / 0.7) < 1e-9 and g["anchor_below_mps"] == 0.0
    )
    assert doc["ade_m"] == best <= plain
    reading = base.plan_reading
    assert (reading.lag_s, reading.max_stretch, reading.anchor_below_mps) == (
        doc["lag_s"],
        doc["max_stretch"],
        doc["anchor_below_mps"],
    )
    stale = {**doc, "version": READING_VERSION - 1, "lag_s": 9.0}
    path.write_text(json.dumps(stale))
    try:
        assert load_or_fit_plan_reading(base) == reading
        assert json.loads(path.read_text())["version"] == READING_VERSION
    finally:
        path.write_text(json.dumps(doc))


def test_train_all_for_known_inputs_fine_tunes_the_logged_cde_stage(base, tmp_path):
    """``pincode train all --inputs known``: the CDE stage on the logged odometry, ``known_60`` fine-tuned from
    it on known inputs, the curriculum from ``known_60``; every model records the plan reading it was trained
    with, and the run's model is chosen among the known-input stages only."""
    import json

    from pincode.cli import main
    from pincode.forecast.service import stored_plan_reading

    out = tmp_path / "run"
    profile = tmp_path / "tiny.toml"
    profile.write_text(
        f'extends = "demo"\n[model]\nhistory_s = {CONFIG.history_s}\n'
        "[train]\neval_windows = 16\ncurriculum_horizons_s = [120]\ncalibrate_references = false\n",
        encoding="utf-8",
    )
    argv = ["train", "all", "--dataset", str(base.path), "--out", str(out), "--profile", str(profile)]
    main([*argv, "--inputs", "known", "--max-steps", "2", "--quiet"])
    assert {"ae", "cde_60", "known_60", "curriculum_120"} <= {p.name for p in out.iterdir()}
    known = json.loads((out / "known_60" / "model" / "config.json").read_text())["extra"]
    assert known["train"]["inputs"] == "known" and known["plan_reading"]["lag_s"] == base.plan_reading.lag_s
    cde = json.loads((out / "cde_60" / "model" / "config.json").read_text())["extra"]
    assert cde["train"]["inputs"] == "logged"  # the proxy pretraining
    assert stored_plan_reading(out / "known_60" / "model") == base.plan_reading
    # the odometry fit corrects the logged odometry only: the plans' references reach the known stages as planned
    calibrates = {
        s: json.loads((out / s / "model" / "config.json").read_text())["model"]["calibrate_controls"]
        for s in ("cde_60", "known_60", "curriculum_120")
    }
    assert calibrates == {"cde_60": True, "known_60": False, "curriculum_120": False}
    # the fine-tune starts from the CDE stage: its first weights are the CDE stage's, then they move
    from pincode.model.artifact import load_artifact

    a, b = load_artifact(out / "cde_60" / "model"), load_artifact(out / "known_60" / "model")
    moved = [k for k, v in a.state_dict().items() if not torch.equal(v, b.state_dict()[k])]
    assert moved and all(not k.startswith("autoencoder") for k in moved)
    # an ablation of this run is trained as it is: the logged CDE stage, then the known fine-tune
    from pincode.settings import Settings
    from pincode.train.ablations import train_ablations

    stage = Settings.load(profile).stage
    stage = dataclasses.replace(
        stage,
        train=dataclasses.replace(
            stage.train,
            inputs="known",
            cde=dataclasses.replace(stage.train.cde, max_steps=2),
            known=dataclasses.replace(stage.train.known, max_steps=2),
        ),
    )
    result = train_ablations(base.path, stage, out, ablations=("no_history",))["no_history"]
    ablation = out / "ablations" / "no_history"
    assert result.stage == "known_60" and (ablation / "cde_60" / "model").is_dir()
    extra = json.loads((ablation / "known_60" / "model" / "config.json").read_text())["extra"]
    assert extra["train"]["inputs"] == "known"


def test_a_learned_baseline_for_known_inputs_is_pretrained_on_logged_then_fine_tuned_on_known(base, tmp_path):
    """As PINCoDE: ``[train.cde]`` steps on the logged odometry, then ``[train.known]`` steps on known inputs
    (both counted); the artifact records the inputs, and an evaluation on other inputs refuses it."""
    import json

    from pincode.baselines.config import BaselineConfig
    from pincode.cli.evaluate import _check_trained_inputs
    from pincode.core.errors import PincodeError
    from pincode.model.config import ModelConfig
    from pincode.train.baselines import KNOWN_CHECKPOINT, BaselineTraining, train_baseline
    from pincode.train.config import Schedule, TrainConfig

    def config(inputs: str) -> BaselineTraining:
        train = TrainConfig(
            cde=Schedule(batch_size=4, epochs=1, max_steps=2),
            known=Schedule(batch_size=4, epochs=1, max_steps=3),
            eval_every=50,
            horizon_s=10,
            eval_windows=4,
            inputs=inputs,
        )
        return BaselineTraining(model=ModelConfig(), train=train, learned=BaselineConfig(layers=1, param_tolerance=0.2))

    out = tmp_path / "baselines"
    summary = train_baseline("gru", base.path, config("known"), out)
    assert summary["steps"] == 2 + 3 and (out / "gru" / KNOWN_CHECKPOINT).is_file()
    trained = json.loads((out / "gru" / "model" / "config.json").read_text())["trained"]
    assert trained["train"]["inputs"] == "known" and trained["steps"] == 5
    _check_trained_inputs(out, "gru", "known")
    with pytest.raises(PincodeError, match="trained on known inputs"):
        _check_trained_inputs(out, "gru", "logged")
    logged = train_baseline("gru", base.path, config("logged"), tmp_path / "logged")
    assert logged["steps"] == 2 and not (tmp_path / "logged" / "gru" / KNOWN_CHECKPOINT).exists()


def test_a_full_baselines_known_phase_reads_the_references_uncalibrated_when_the_profile_says_so(base, tmp_path):
    """``[train] calibrate_references = false``: a ``*_full`` baseline's logged phase corrects the odometry by
    the online fit, its known phase (and the saved artifact, so every later forecast) does not apply it to the
    plans' references, as PINCoDE's known stage; the default keeps applying it."""
    from pincode.baselines.artifact import load_baseline
    from pincode.baselines.config import BaselineConfig
    from pincode.model.config import ModelConfig
    from pincode.train.baselines import BaselineTraining, train_baseline
    from pincode.train.config import Schedule, TrainConfig

    model = ModelConfig(history_s=CONFIG.history_s, history_calibration=True, history_correction=True)
    seen = {}
    for calibrate in (True, False):
        train = TrainConfig(
            cde=Schedule(batch_size=4, epochs=1, max_steps=1),
            known=Schedule(batch_size=4, epochs=1, max_steps=1),
            horizon_s=10,
            eval_windows=4,
            inputs="known",
            calibrate_references=calibrate,
        )
        config = BaselineTraining(model=model, train=train, learned=BaselineConfig(layers=1, param_tolerance=0.2))
        out = tmp_path / str(calibrate)
        train_baseline("gru_full", base.path, config, out)
        loaded = load_baseline(out / "gru_full" / "model")
        seen[calibrate] = (loaded.spec.calibrate_controls, loaded.inputs.history_encoder.calibrate_controls)
    assert seen == {True: (True, True), False: (False, False)}
