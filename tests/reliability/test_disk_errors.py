"""Scenario 3: disk full (ENOSPC) and permission (EACCES) errors during lake writes and checkpoint
saves, injected at fault points (root writes through chmod'ed folders, so they cannot be provoked):
the task fails loudly, never reports success, and the previous version stays intact."""

from __future__ import annotations

import errno
import hashlib
import shutil

import pytest
import torch

from pincode.core import faults
from pincode.core.config import load_section
from pincode.lake import layout
from pincode.lake.config import IngestConfig
from pincode.lake.duck import connect
from pincode.lake.ingest import ingest
from tests.reliability import fleet
from tests.reliability.lakecheck import catalog_rows, invariants, lake_fingerprint, published_files

# (point@hit, action, what must be unchanged afterwards: "all" published files, the published
# "days" (the run's file commit already recorded its undated quarantine), or each day "old-or-new")
LAKE_FAULTS = [
    ("lake.land.write@2", "enospc", "all"),  # landing a chunk
    ("atomic.file.before_replace@1", "eacces", "all"),  # the undated-quarantine file
    ("lake.catalog.before_commit@1", "enospc", "all"),  # the commit transaction of the files
    ("lake.publish.write_group@1", "enospc", "days"),  # the staged partition of day 1
    ("atomic.dir.before_swap@3", "enospc", "old-or-new"),  # day 2's swap: day 1 is already published
]


@pytest.fixture(scope="module")
def lakes(tmp_path_factory):
    """The first-delivery lake, a clean second-delivery lake's fingerprint, the source and config."""
    root = tmp_path_factory.mktemp("disk")
    source = fleet.first_delivery(root / "source")
    config = load_section(fleet.write_profile(root), "ingest", IngestConfig)
    first = root / "first"
    ingest(source, first, config)
    fleet.second_delivery(source)
    clean = root / "clean"
    shutil.copytree(first, clean)
    ingest(source, clean, config)
    return dict(
        root=root,
        source=source,
        config=config,
        first=first,
        clean=lake_fingerprint(clean),
        clean_files=_published(clean),
    )


def _published(lake):
    return {p.relative_to(lake).as_posix(): p.read_bytes() for p in published_files(lake)}


@pytest.mark.parametrize("point,action,untouched", LAKE_FAULTS, ids=[f[0] for f in LAKE_FAULTS])
def test_lake_write_error_fails_loudly_and_keeps_the_previous_version(
    lakes, tmp_path, monkeypatch, point, action, untouched
):
    """Pass: the ingest raises the injected OSError (no summary is returned); the run is recorded
    as failed with the error text; for faults before the files commit every published file is
    byte-identical to before (a failed run removes the undated quarantine it wrote before its files
    commit failed), before the first swap every published day is, and later each published day
    file is the old one, the one the catalog records, or (for a day still marked dirty) the clean
    run's; a rerun without the fault equals the clean lake."""
    lake = tmp_path / "lake"
    shutil.copytree(lakes["first"], lake)
    before = _published(lake)
    monkeypatch.setenv(faults.ENV, f"{point}:{action}")
    faults.reset()
    with pytest.raises(OSError) as info:
        ingest(lakes["source"], lake, lakes["config"])
    assert info.value.errno == (errno.ENOSPC if action == "enospc" else errno.EACCES)
    monkeypatch.delenv(faults.ENV)
    con = connect(layout.catalog_path(lake), read_only=True)
    status, message = con.execute("select status, message from runs order by run_id desc limit 1").fetchall()[0]
    con.close()
    assert status == "failed" and "injected at fault point" in message
    after = _published(lake)
    days = lambda files: {k: v for k, v in files.items() if "/date=" in k}  # noqa: E731
    if untouched == "all":
        assert after == before
    elif untouched == "days":
        assert days(after) == days(before)
    else:
        rows = catalog_rows(lake)
        partitions = {row[0].isoformat(): row[6] for row in rows["partitions"]}
        dirty = {row[0].isoformat() for row in rows["dirty_days"]}
        for rel, data in days(after).items():
            day = rel.split("/")[1].removeprefix("date=")
            recorded = rel.startswith("poses/") and partitions.get(day) == hashlib.sha256(data).hexdigest()
            assert recorded or data == before.get(rel) or (day in dirty and data == lakes["clean_files"][rel]), rel
    faults.reset()
    ingest(lakes["source"], lake, lakes["config"])
    assert invariants(lake) == []
    assert lake_fingerprint(lake) == lakes["clean"]


def test_cli_reports_a_disk_error_and_no_summary(lakes, tmp_path, runner):
    """Pass: ``pincode ingest`` hitting ENOSPC exits non-zero, names the error on stderr and prints
    no 'days published' summary."""
    lake = tmp_path / "lake"
    shutil.copytree(lakes["first"], lake)
    log = tmp_path / "ingest.log"
    profile = fleet.write_profile(tmp_path)
    status = runner.run(
        ["ingest", str(lakes["source"]), "--lake", str(lake), "--profile", str(profile)],
        {faults.ENV: "lake.publish.write_group@1:enospc"},
        log,
    )
    text = log.read_text()
    assert status not in (0, -9) and "No space left on device" in text
    assert "days published" not in text


def _module():
    torch.manual_seed(0)
    return torch.nn.Linear(3, 2)


@pytest.mark.parametrize("rule", ["train.checkpoint.write:enospc", "atomic.file.before_replace:eacces"])
def test_checkpoint_save_error_keeps_the_previous_checkpoint(tmp_path, monkeypatch, rule):
    """Pass: a checkpoint save hitting ENOSPC/EACCES raises OSError; the previous checkpoint still
    loads with its old step and no temporary file is left beside it."""
    from pincode.train.checkpoint import load_checkpoint, save_checkpoint

    module, path = _module(), tmp_path / "run.pt"
    save_checkpoint(path, {"model": module.state_dict(), "step": 4}, module)
    monkeypatch.setenv(faults.ENV, rule)
    faults.reset()
    with torch.no_grad():
        module.weight.add_(1.0)
    with pytest.raises(OSError):
        save_checkpoint(path, {"model": module.state_dict(), "step": 5}, module)
    monkeypatch.delenv(faults.ENV)
    assert load_checkpoint(path)["step"] == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.pt"]


def test_training_stops_on_a_failing_checkpoint_save(tmp_path, monkeypatch):
    """Pass: ``train_loop`` whose second checkpoint save hits ENOSPC raises OSError (it does not
    report a finished stage) and the checkpoint on disk is the first one, still loadable."""
    from pincode.core.stats import NormStats
    from pincode.model.config import ModelConfig
    from pincode.model.losses import LossWeights
    from pincode.model.pincode_model import PINCoDE
    from pincode.train.checkpoint import load_checkpoint
    from pincode.train.config import LoopSettings
    from pincode.train.data import TensorSource
    from pincode.train.loop import train_loop
    from pincode.train.objectives import ForecastObjective
    from tests.model.synthetic import fleet as synthetic

    torch.manual_seed(0)
    stats = NormStats(x_mean=25.0, y_mean=15.0, pos_std=15.0, v_std=0.5, omega_std=0.15)
    objective = ForecastObjective(PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8), stats), LossWeights())
    poses, controls = synthetic(8, 2, 6, seed=1)
    monkeypatch.setenv(faults.ENV, "train.checkpoint.write@2:enospc")
    faults.reset()
    with pytest.raises(OSError):
        train_loop(
            objective,
            TensorSource(poses, controls, batch_size=4, seed=0),
            LoopSettings(lr=1e-3, lr_min=1e-5, epochs=3, eval_every=2),
            checkpoint_path=tmp_path / "run.pt",
        )
    monkeypatch.delenv(faults.ENV)
    state = load_checkpoint(tmp_path / "run.pt")
    assert 0 < state["step"] < 6 and not state["finished"]


def test_model_artifact_save_error_keeps_the_previous_artifact(tmp_path, monkeypatch):
    """Pass: ``save_artifact`` whose folder swap hits EACCES raises OSError; the previous artifact
    loads with its old weights and no staged folder is left."""
    from pincode.core.stats import NormStats
    from pincode.model.artifact import load_artifact, save_artifact
    from pincode.model.config import ModelConfig
    from pincode.model.pincode_model import PINCoDE

    stats = NormStats(x_mean=1.0, y_mean=2.0, pos_std=3.0, v_std=0.5, omega_std=0.2)
    torch.manual_seed(0)
    old = PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8), stats)
    save_artifact(old, tmp_path / "model")
    torch.manual_seed(1)
    new = PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8), stats)
    monkeypatch.setenv(faults.ENV, "atomic.dir.before_swap:eacces")
    faults.reset()
    with pytest.raises(PermissionError):
        save_artifact(new, tmp_path / "model")
    monkeypatch.delenv(faults.ENV)
    loaded = load_artifact(tmp_path / "model")
    for name, tensor in old.state_dict().items():
        assert torch.equal(loaded.state_dict()[name], tensor.float())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model"]
