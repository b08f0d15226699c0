"""The ADE gate end to end on a real MLflow server: promotions and rejections decided against a champion.

A tiny source whose logged odometry is biased (``v`` read 30 % high, a 0.1 rad/s gyro bias) makes the
raw unicycle drift, so a tiny PINCoDE trained for a few hundred steps honestly beats it. The retrain's
library functions (what ``flows/evaluate_register.py`` calls, task by task: train, evaluate the
challenger, re-evaluate the champion on the same windows, register, gate) run four times:

1. 150 steps: the first champion (promote);
2. 80 steps: past the unicycle bar but worse than the champion, re-evaluated on the same windows:
   rejected at the champion check, the reason in the result and the MLflow version and run tags;
3. 400 steps: better than the champion: promoted, the old one ``previous-champion``;
4. a rollback moves ``@champion`` back, and ``models:/NAME@champion`` through the pyfunc serves the
   previous version's forecasts again;

then champions with corrupted artefacts (bad ``config.json``, no weights, mis-shaped weights) are
refused with a named ``DataError`` and the gate's verdict on a good challenger is ``reject``.
"""

from __future__ import annotations

import json
import shutil

import mlflow.pyfunc
import numpy as np
import pandas as pd
import pytest
import torch
from safetensors.torch import load_file, save_file

from pincode.core.checksums import sha256_file
from pincode.core.errors import DataError
from pincode.data.build import build_dataset
from pincode.forecast.pyfunc import INPUT_COLUMNS, forecast_frame, log_forecaster
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.model.artifact import load_artifact
from pincode.registry.config import TrackingConfig
from pincode.registry.gates import ade_at
from pincode.registry.tracking import Tracker
from pincode.retrain.evaluate_register import (
    evaluate_challenger,
    evaluate_champion,
    gate_challenger,
    register_challenger,
)
from pincode.settings import Settings
from pincode.train.stages import train_autoencoder, train_cde
from tests.flows.tiny import write_profile, write_source

pytestmark = [pytest.mark.slow, pytest.mark.services]  # a real MLflow server; about 60 s

MODEL = "pincode-forecaster-gate-e2e"
H = 20
"""The tiny profile's gated horizon [s]."""


def profile(path, steps: int):
    """The flow tests' tiny profile with a learning rate and epochs that let ``steps`` CDE steps run."""
    write_profile(path, steps=steps, ae_steps=60, unicycle_margin=0.05, model_name=MODEL)
    text = path.read_text()
    for table, extra in (("[train.cde]", "lr = 3e-3\n"), ("[train.autoencoder]", "")):
        assert f"{table}\nepochs = 50\n" in text
        text = text.replace(f"{table}\nepochs = 50\n", f"{table}\n{extra}epochs = 100000\n")
    path.write_text(text)
    return Settings.load(str(path))


def request(robots: int = 2, steps: int = 21) -> pd.DataFrame:
    """A pyfunc window frame: two windows of ``robots`` robots driving arcs."""
    assert list(INPUT_COLUMNS) == ["window_id", "robot", "step", "v", "omega", "x0", "y0", "theta0"]
    rows = [
        [w, r, k, 0.8 + 0.2 * r, 0.1 * (w - 1), 3.0 * r, 1.0 * w, 0.3 * r]
        for w in (0, 1)
        for r in range(robots)
        for k in range(steps)
    ]
    return pd.DataFrame(rows, columns=list(INPUT_COLUMNS)).astype({"step": float})  # the signature's type


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    root = tmp_path_factory.mktemp("gate-e2e")
    write_source(root / "source", v_scale=1.3, omega_bias=0.1)
    ingest(root / "source", root / "lake", IngestConfig())
    settings = profile(root / "base.toml", 1)
    info = build_dataset(root / "lake", root / "datasets", settings.dataset)
    # the autoencoder once: every retrain's profile has the same [train.autoencoder], so the flow's
    # train-autoencoder task is a cache hit after the first retrain; each retrain copies this one
    train_autoencoder(info.path, settings.stage, root / "autoencoder")
    return root, info


def retrain(tracker, root, info, steps: int, name: str) -> dict:
    """One retrain through the flow's library functions; the gate's result, the model folder and ADEs."""
    settings = profile(root / f"{name}.toml", steps)
    horizons = settings.gate_horizons_s()
    out = root / "runs" / name
    run_id = tracker.start_run(name, {"train.cde.max_steps": steps})
    shutil.copytree(root / "autoencoder" / "ae", out / "ae")  # the cached autoencoder (see ``source``)
    model_dir = train_cde(info.path, settings.stage, out).artifact
    evaluation = evaluate_challenger(info.path, model_dir, out / "report", settings.evaluate, horizons)
    champ = tracker.champion()
    champion = None
    if champ is not None:
        champion = evaluate_champion(
            lambda folder: tracker.download_forecaster(champ.version, folder),
            champ.version,
            info.path,
            out,
            settings.evaluate,
            horizons,
        )
    version = register_challenger(tracker, run_id, model_dir, evaluation, champion, info.id)
    decision = gate_challenger(tracker, version, evaluation, champion, settings.gates)
    tracker.end_run(run_id)
    report = json.loads(open(evaluation["json"]).read())
    return {**decision, "model_dir": model_dir, "run_id": run_id, "report": report, "settings": settings}


def test_promote_reject_against_champion_promote_rollback_and_broken_champions(
    source, mlflow_server, tmp_path, monkeypatch
):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", mlflow_server)
    root, info = source
    tracker = Tracker(TrackingConfig(tracking_uri=mlflow_server, model_name=MODEL))

    first = retrain(tracker, root, info, 150, "first")
    uni = ade_at(first["report"], "unicycle", H)
    assert first["verdict"] == "promote" and first["reason"].startswith("first champion")
    assert first["challenger_ade_m"] < 0.95 * uni  # the model really beats the biased odometry
    assert tracker.aliases()["champion"] == first["version"]

    worse = retrain(tracker, root, info, 80, "worse")
    assert worse["challenger_ade_m"] < 0.95 * uni, "the worse model must pass the unicycle check"
    assert worse["verdict"] == "reject" and worse["champion"] == first["version"]
    assert f"is not below champion v{first['version']}" in worse["reason"]
    # the champion was re-evaluated on the same windows and scored what it scored when it was promoted
    assert worse["champion_ade_m"] == pytest.approx(first["challenger_ade_m"], rel=1e-9)
    assert worse["champion_ade_m"] < worse["challenger_ade_m"]
    tags = tracker.version(worse["version"]).tags
    assert tags["gate.verdict"] == "reject" and tags["gate.reason"] == worse["reason"]
    assert tags["gate.check.unicycle"] == "true" and tags["gate.check.champion"] == "false"
    assert tags["champion_version"] == first["version"]
    run_tags = tracker.client.get_run(worse["run_id"]).data.tags
    assert run_tags["gate.verdict"] == "reject" and run_tags["gate.reason"] == worse["reason"]
    assert tracker.aliases()["champion"] == first["version"]

    better = retrain(tracker, root, info, 400, "better")
    assert better["verdict"] == "promote" and better["reason"].startswith(f"beats champion v{first['version']}")
    assert better["challenger_ade_m"] < first["challenger_ade_m"]
    assert better["previous_champion"] == first["version"]
    assert tracker.aliases()["champion"] == better["version"]
    assert tracker.aliases()["previous-champion"] == first["version"]
    assert tracker.version(better["version"]).tags["gate.check.champion"] == "true"

    # serving: @champion is the better model, then after a rollback the first one again
    frame = request()
    expected = {k: forecast_frame(load_artifact(r["model_dir"]), frame) for k, r in (("1", first), ("3", better))}
    assert not np.allclose(expected["1"][["x", "y"]].to_numpy(), expected["3"][["x", "y"]].to_numpy(), atol=1e-3)

    def served() -> pd.DataFrame:
        return mlflow.pyfunc.load_model(f"models:/{MODEL}@champion").predict(frame)

    cols = ["x", "y", "theta"]
    np.testing.assert_allclose(served()[cols].to_numpy(), expected["3"][cols].to_numpy(), rtol=1e-5, atol=1e-5)
    assert tracker.rollback("e2e: the better model misbehaves in the field", by="test") == (
        first["version"],
        better["version"],
    )
    assert tracker.aliases()["champion"] == first["version"]
    np.testing.assert_allclose(served()[cols].to_numpy(), expected["1"][cols].to_numpy(), rtol=1e-5, atol=1e-5)

    # broken champions: each refused by name, and the gate rejects a good challenger (fail closed)
    settings = first["settings"]
    horizons = settings.gate_horizons_s()
    good = better["report"]
    evaluation = {"json": str(tmp_path / "good.json"), "report_dir": str(tmp_path)}
    (tmp_path / "good.json").write_text(json.dumps(good))

    def bad_config(folder):
        (folder / "config.json").write_text('{"format": ')

    def no_weights(folder):
        (folder / "weights.safetensors").unlink()

    def misshaped(folder):
        state = load_file(str(folder / "weights.safetensors"))
        key = next(k for k, v in state.items() if v.ndim == 2)
        state[key] = torch.zeros(state[key].shape[0] + 1, state[key].shape[1])
        save_file(state, str(folder / "weights.safetensors"))
        doc = json.loads((folder / "config.json").read_text())
        doc["weights_sha256"] = sha256_file(folder / "weights.safetensors")  # consistent, just the wrong shape
        (folder / "config.json").write_text(json.dumps(doc))

    for name, corrupt, message in (
        ("bad-config", bad_config, "invalid JSON"),
        ("no-weights", no_weights, "weights.safetensors not found"),
        ("misshaped", misshaped, "size mismatch"),
    ):
        folder = tmp_path / name / "model"
        shutil.copytree(first["model_dir"], folder)
        corrupt(folder)
        run_id = tracker.start_run(name, {})
        broken = tracker.register(log_forecaster(tracker, run_id, folder), run_id)
        tracker.end_run(run_id)
        tracker.promote(broken, f"e2e: {name} promoted by hand", by="test")
        with pytest.raises(DataError, match=f"(?s)champion v{broken} cannot be loaded: .*{message}") as caught:
            evaluate_champion(
                lambda f, v=broken: tracker.download_forecaster(v, f),
                broken,
                info.path,
                tmp_path / name,
                settings.evaluate,
                horizons,
            )
        # what evaluate-champion hands the gate for a champion it cannot re-evaluate (flows/evaluate_register.py)
        failed = {"version": broken, "json": None, "dataset_id": None, "error": f"DataError: {caught.value}"}
        run_id = tracker.start_run(f"{name}-challenger", {})
        challenger = tracker.register(log_forecaster(tracker, run_id, better["model_dir"]), run_id)
        tracker.end_run(run_id)
        decision = gate_challenger(tracker, challenger, evaluation, failed, settings.gates)
        assert decision["verdict"] == "reject" and decision["champion"] == broken, name
        assert f"champion v{broken} ADE@{H}s is missing" in decision["reason"]
        assert f"re-evaluation failed: DataError: champion v{broken} cannot be loaded" in decision["reason"]
        assert tracker.version(challenger).tags["gate.verdict"] == "reject"
