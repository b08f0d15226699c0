"""The monthly retrain end to end on tiny data, against a real Prefect server and a real MLflow server.

One story, in order: a run whose training fails (a data error, not retried) -> a rerun that
reuses the cached ingest and dataset, registers its undertrained model and is **rejected** by a gate
with a real margin (5 % below the unicycle): no champion alias, the report says why -> an operator
promotes that version by hand (``pincode registry promote``) -> a run with a deliberately worse
(barely trained) model that is registered as challenger, is evaluated beside the re-evaluated
champion and leaves ``champion`` in place.
"""

import asyncio
import json

import pytest

from flows.monthly_retrain import monthly_retrain
from pincode.registry.config import TrackingConfig
from pincode.registry.tracking import Tracker
from tests.flows.tiny import MONTH, write_profile, write_source

pytestmark = pytest.mark.slow

MODEL = "pincode-forecaster-e2e"


def retrain(root, profile, baselines="unicycle,constant_velocity"):
    return monthly_retrain(
        month=MONTH,
        source=str(root / "source"),
        profile=str(profile),
        data_root=str(root / "data"),
        baselines=baselines,
    )


def test_fail_rerun_promote_then_worse_model_keeps_champion(on_services, tmp_path):
    write_source(tmp_path / "source")
    failing = write_profile(tmp_path / "failing.toml", horizon_s=90, model_name=MODEL)  # CDE horizon > 60 s windows
    good = write_profile(tmp_path / "good.toml", steps=40, ae_steps=60, model_name=MODEL)
    worse = write_profile(tmp_path / "worse.toml", steps=1, ae_steps=1, model_name=MODEL)
    tracker = Tracker(TrackingConfig(model_name=MODEL))

    with pytest.raises(Exception, match="horizon"):
        retrain(tmp_path, failing)
    failed_runs = tracker.client.search_runs([tracker.experiment_id], "attributes.status = 'FAILED'")
    assert failed_runs and failed_runs[0].data.tags["month"] == MONTH

    first = retrain(tmp_path, good, baselines="unicycle,cv,gru")  # a learned baseline trained beside the model
    assert first["cached"] == {"ingest": True, "dataset": True}  # reused after the failed run
    assert first["verdict"] == "reject" and first["champion"] is None
    assert "is not below unicycle" in first["reason"] and "by margin 5%" in first["reason"]
    assert "champion" not in tracker.aliases() and tracker.aliases()["challenger"] == first["version"]
    v1 = tracker.version(first["version"])
    assert v1.tags["gate.verdict"] == "reject" and v1.tags["gate.check.unicycle"] == "false"
    assert float(v1.tags["ade_m.20s"]) >= 0.95 * float(v1.tags["unicycle_ade_m.20s"])
    rejected = asyncio.run(_artifact("retrain-report"))
    assert "Verdict: reject" in rejected.data and first["reason"] in rejected.data
    for key in ("ade_m.20s", "ade_m.60s", "unicycle_ade_m.20s", "dataset_id", "git_commit"):
        assert v1.tags.get(key), key
    assert v1.tags["dataset_id"] == first["dataset"]
    run = tracker.client.get_run(first["run_id"])
    assert run.info.status == "FINISHED" and run.data.params["train.cde.max_steps"] == "40"
    assert tracker.client.get_metric_history(first["run_id"], "ae/train_loss") or any(
        k.startswith("ae/") for k in run.data.metrics
    )
    assert run.inputs.dataset_inputs[0].dataset.name == first["dataset"]
    artifacts = {a.path for a in tracker.client.list_artifacts(first["run_id"], "evaluation")}
    assert {"evaluation/evaluation.json", "evaluation/retrain_report.md"} <= artifacts
    evaluation = tracker.client.download_artifacts(first["run_id"], "evaluation/evaluation.json", str(tmp_path))
    models = json.loads(open(evaluation).read())["models"]
    assert {"pincode", "unicycle", "constant_velocity", "gru"} <= set(models)
    assert models["gru"]["ade_m"]["20"] > 0  # trained and scored on the same windows
    # the run's model is the training stage best at the selection horizon, tagged with why
    assert first["selected_stage"] in {"cde_20", "curriculum_40", "curriculum_60"}
    assert run.data.tags["selected_stage"] == first["selected_stage"]
    assert f"{first['selected_stage']} has the lowest validation ADE at 20 s" in run.data.tags["selected_stage.reason"]

    tracker.promote(first["version"], "e2e: promoted by hand to exercise the champion re-evaluation", by="test")
    second = retrain(tmp_path, worse)
    assert second["cached"] == {"ingest": True, "dataset": True}
    assert second["verdict"] == "reject" and second["champion"] == first["version"]
    aliases = tracker.aliases()
    assert aliases["champion"] == first["version"] and aliases["challenger"] == second["version"]
    v2 = tracker.version(second["version"])
    assert v2.tags["gate.verdict"] == "reject"
    assert float(v2.tags["champion_ade_m.20s"]) < float(
        v2.tags["ade_m.20s"]
    )  # champion re-evaluated on the same windows
    assert v2.tags["champion_version"] == first["version"]

    report = asyncio.run(_artifact("retrain-report"))
    assert report is not None and "Verdict: reject" in report.data and "ADE@20s" in report.data
    assert "Model of this run: " in report.data


async def _artifact(key):
    from prefect.client.orchestration import get_client

    async with get_client() as client:
        return await _latest(client, key)


async def _latest(client, key):
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterKey

    found = await client.read_artifacts(
        artifact_filter=ArtifactFilter(key=ArtifactFilterKey(any_=[key])), limit=1, sort="CREATED_DESC"
    )
    return found[0] if found else None
