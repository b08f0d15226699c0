"""Scenario 6 (registry concurrency) and scenario 7 (registered weights checked against the
version's tag).

Also proven elsewhere (referenced, not repeated): ``tests/registry/test_gates.py`` (gates fail
closed on a tie, NaN, a missing metric, a champion evaluated on other windows),
``tests/registry/test_tracking.py`` and ``tests/registry/test_cli.py`` (rollback in one command).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from pincode.errors import PincodeError
from pincode.model.artifact import read_artifact_config, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.model.stats import ModelStats
from pincode.tracking import CHAMPION, PREVIOUS, WEIGHTS_TAG, Tracker, TrackingConfig

ROOT = Path(__file__).resolve().parents[2]
PER_PROCESS = 2


@pytest.fixture(scope="module")
def model_folder(tmp_path_factory):
    torch.manual_seed(0)
    stats = ModelStats(x_mean=1.0, y_mean=2.0, pos_std=3.0, v_std=0.5, omega_std=0.2)
    return save_artifact(PINCoDE(ModelConfig(n_robots=2, ae_hidden=8, field_hidden=8), stats),
                         tmp_path_factory.mktemp("reg") / "model")


def test_two_processes_registering_get_distinct_versions_and_one_champion(mlflow_server, model_folder, tmp_path):
    """Pass: two processes each register and promote 2 versions against one real MLflow server at
    the same time; the 4 versions are distinct and numbered 1..4; polling the aliases throughout,
    once a champion exists there is exactly one at every poll and it names a registered version;
    at the end previous-champion differs from champion and the champion was promoted by one of the
    two processes. (Inside one promotion previous-champion is moved first, so a poll can see it
    equal to champion for a moment; counted and printed.)"""
    name = "pincode-forecaster-concurrency"
    procs = [subprocess.Popen([sys.executable, str(Path(__file__).with_name("registry_worker.py")), mlflow_server, name,
                               str(model_folder), str(PER_PROCESS), who, str(tmp_path / f"{who}.json")], cwd=ROOT,
                              stderr=open(tmp_path / f"{who}.log", "wb"))
             for who in ("alice", "bob")]
    tracker = Tracker(TrackingConfig(tracking_uri=mlflow_server, model_name=name))
    snapshots = []
    deadline = time.monotonic() + 400
    while any(p.poll() is None for p in procs) and time.monotonic() < deadline:
        snapshots.append(tracker.aliases())
        time.sleep(0.1)
    for who, proc in zip(("alice", "bob"), procs):
        assert proc.wait(timeout=60) == 0, (tmp_path / f"{who}.log").read_text()[-3000:]
    snapshots.append(tracker.aliases())
    got = {who: json.loads((tmp_path / f"{who}.json").read_text()) for who in ("alice", "bob")}
    versions = got["alice"] + got["bob"]
    assert sorted(versions, key=int) == [str(v) for v in range(1, 2 * PER_PROCESS + 1)]
    seen_champion, transient = False, 0
    for aliases in snapshots:
        if CHAMPION not in aliases:
            assert not seen_champion, f"the champion disappeared: {aliases}"
            continue
        seen_champion = True
        assert aliases[CHAMPION] in versions
        transient += aliases.get(PREVIOUS) == aliases[CHAMPION]  # inside promote: previous set, champion next
    assert seen_champion
    assert snapshots[-1][PREVIOUS] != snapshots[-1][CHAMPION]
    champion = tracker.champion()
    assert champion.tags["alias.by"] in ("alice", "bob")
    print(f"registry: {len(versions)} versions from 2 processes, {len(snapshots)} alias polls, "
          f"{transient} polls inside a promotion (previous-champion = champion)")


def test_downloaded_weights_are_checked_against_the_version_tag(model_folder, tmp_path):
    """Pass: a registered version carries ``weights_sha256`` = the artifact's hash; downloaded as
    stored it passes; after one byte of the stored weights.safetensors is flipped in the artifact
    store, downloading that version is refused with a clear error (nothing loads the weights)."""
    tracker = Tracker(TrackingConfig(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db",
                                     artifact_location=(tmp_path / "artifacts").as_uri(), model_name="tamper"))
    run_id = tracker.start_run("tamper", {"n": 1})
    version = tracker.register(tracker.log_forecaster(run_id, model_folder), run_id, {})
    tracker.end_run(run_id)
    assert tracker.version(version).tags[WEIGHTS_TAG] == read_artifact_config(model_folder)["weights_sha256"]
    tracker.download_forecaster(version, tmp_path / "ok")
    stored = [p for p in (tmp_path / "artifacts").rglob("weights.safetensors")]
    assert stored
    for path in stored:
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0x10
        path.write_bytes(bytes(data))
    with pytest.raises(PincodeError, match="does not match the version's weights_sha256"):
        tracker.download_forecaster(version, tmp_path / "bad")
