"""Training stages under `torchrun` (2 processes, DDP on gloo) through the flow's launcher option."""

import json
from pathlib import Path

import pytest

from flows.train_forecaster import launch_stage, stage_config
from pincode.config import load_section
from pincode.errors import DataError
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


def test_a_stage_runs_under_torchrun(dataset):
    root, profile, path = dataset
    out = str(root / "run")
    ae = launch_stage(TORCHRUN, "ae", path, out, str(profile), run_id=None)
    assert ae["stage"] == "ae" and ae["steps"] >= 1 and ae["outputs"] == [ae["artifact"]]
    assert Path(ae["artifact"], "config.json").is_file()
    assert json.loads(Path(out, "ae", "metrics.json").read_text())["stage"] == "ae"
    assert stage_config(str(profile)).train.autoencoder.max_steps == 2


def test_a_failing_stage_is_a_data_error(dataset):
    root, profile, path = dataset
    with pytest.raises(DataError, match="curriculum"):  # no CDE stage in this run folder yet
        launch_stage("subprocess", "curriculum", path, str(root / "empty-run"), str(profile), run_id=None)
