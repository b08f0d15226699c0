"""Training stages under `torchrun` (2 processes, DDP on gloo) through the flow's launcher option."""

import json
import logging
from pathlib import Path

import pytest

from flows.train_forecaster import launch_stage, stage_config
from pincode.core.config import load_section
from pincode.core.errors import DataError
from tests.flows.tiny import write_profile, write_source

pytestmark = pytest.mark.slow

TORCHRUN = "torchrun-2"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from pincode.data.build import build_dataset
    from pincode.data.config import DatasetConfig
    from pincode.data.resample import resample_lake
    from pincode.lake.config import IngestConfig
    from pincode.lake.ingest import ingest

    root = tmp_path_factory.mktemp("launch")
    profile = write_profile(root / "tiny.toml", steps=2, ae_steps=2)
    lake = root / "lake"
    ingest(write_source(root / "source", robots=2, minutes=6), lake, load_section(profile, "ingest", IngestConfig))
    resample_lake(lake, load_section(profile, "dataset", DatasetConfig))
    info = build_dataset(lake, root / "datasets", load_section(profile, "dataset", DatasetConfig))
    return root, profile, str(info.path)


class _Lines(logging.Handler):
    def __init__(self):
        super().__init__(logging.INFO)
        self.lines: list[str] = []

    def emit(self, record):
        self.lines.append(record.getMessage())


@pytest.fixture(scope="module")
def ddp_ae(dataset):
    """The autoencoder stage launched once under torchrun into ``root/ddp-run`` (the next stages of
    :func:`test_every_stage_and_each_curriculum_horizon_runs_under_torchrun` start from it); its
    result and the lines forwarded from the children at INFO."""
    root, profile, path = dataset
    out = str(root / "ddp-run")
    logger, handler = logging.getLogger("pincode.train.launched"), _Lines()
    level = logger.level
    logger.setLevel(logging.INFO)
    logger.addHandler(handler)
    try:
        ae = launch_stage(TORCHRUN, "ae", path, out, str(profile), run_id=None)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    return out, ae, handler.lines


def test_a_stage_runs_under_torchrun(dataset, ddp_ae):
    root, profile, path = dataset
    out, ae, forwarded = ddp_ae
    assert any(m.startswith("train ae: ") and "steps" in m for m in forwarded), forwarded  # rank 0's progress line
    assert ae["stage"] == "ae" and ae["steps"] >= 1 and ae["outputs"] == [ae["artifact"]]
    assert Path(ae["artifact"], "config.json").is_file()
    assert json.loads(Path(out, "ae", "metrics.json").read_text())["stage"] == "ae"
    assert stage_config(str(profile)).train.autoencoder.max_steps == 2


def test_every_stage_and_each_curriculum_horizon_runs_under_torchrun(dataset, ddp_ae):
    """Each curriculum stage starts from the previous one's artifact, which rank 0 writes: every rank
    must wait for it (before, rank 1 raced ahead: "curriculum_60: no model at .../curriculum_40/model").
    The autoencoder stage ran under torchrun in the same run folder (``ddp_ae``)."""
    root, profile, path = dataset
    out = ddp_ae[0]
    launch_stage(TORCHRUN, "cde", path, out, str(profile), run_id=None)
    last = launch_stage(TORCHRUN, "curriculum", path, out, str(profile), run_id=None)
    horizons = stage_config(str(profile)).train.curriculum_horizons_s
    assert len(horizons) >= 2  # the race needs a stage that starts from another curriculum stage
    assert [s["stage"] for s in last["stages"]] == [f"curriculum_{h}" for h in horizons]
    for h in horizons:
        assert Path(out, f"curriculum_{h}", "model", "config.json").is_file()


def test_a_failing_stage_is_a_data_error(dataset):
    root, profile, path = dataset
    with pytest.raises(DataError, match="curriculum"):  # no CDE stage in this run folder yet
        launch_stage("subprocess", "curriculum", path, str(root / "empty-run"), str(profile), run_id=None)


def test_a_launched_stage_logs_its_per_step_metrics_into_the_flows_mlflow_run(dataset, tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    from pincode.registry.config import TrackingConfig
    from pincode.registry.tracking import Tracker

    root, profile, path = dataset
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)  # the child reads the profile's [tracking], i.e. this
    run_id = Tracker(TrackingConfig(tracking_uri=uri)).start_run("launched", {})
    launch_stage("subprocess", "ae", path, str(root / "tracked-run"), str(profile), run_id=run_id)
    logged = MlflowClient(uri).get_run(run_id).data.metrics
    per_step = [k for k in logged if k.startswith("ae/") and not k.startswith("ae/final_")]
    assert per_step, sorted(logged)  # the child's own per-step metrics, not only the parent's final ones
    assert any(k.startswith("ae/final_") for k in logged)


def test_a_launched_stage_of_a_pinned_run_trains_on_the_pinned_configuration(dataset):
    """A pinned run hands its child the resolved configuration, not the profile's name: the child trains
    the autoencoder for the pinned 1 step although the profile file says 2 (and says 3 by the time it runs)."""
    from flows.pinned import pin

    root, profile, path = dataset
    pinned = pin(str(profile))
    pinned["train"]["autoencoder"]["max_steps"] = 1  # what the run started with
    edited = profile.read_text().replace("max_steps = 2", "max_steps = 3")
    assert edited != profile.read_text()
    pinned_profile = root / "pinned.toml"
    pinned_profile.write_text(edited)  # the profile as it reads mid-run
    pinned["profile"] = str(pinned_profile)
    out = root / "pinned-run"
    ae = launch_stage("subprocess", "ae", path, str(out), pinned, run_id=None)
    assert ae["steps"] == 1
    assert json.loads(Path(out, ".settings-ae.json").read_text())["train"]["autoencoder"]["max_steps"] == 1
    by_name = launch_stage("subprocess", "ae", path, str(root / "by-name-run"), str(pinned_profile), run_id=None)
    assert by_name["steps"] == 3  # the same call with the name reads the file: the test would see a re-read
