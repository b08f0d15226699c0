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

from pincode.core.errors import PincodeError
from pincode.core.stats import NormStats
from pincode.forecast.pyfunc import log_forecaster
from pincode.model.artifact import read_artifact_config, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.registry.config import TrackingConfig
from pincode.registry.tracking import CHAMPION, PREVIOUS, WEIGHTS_TAG, Tracker

ROOT = Path(__file__).resolve().parents[2]
PER_PROCESS = 2
PROMOTIONS = 10


@pytest.fixture(scope="module")
def model_folder(tmp_path_factory):
    torch.manual_seed(0)
    stats = NormStats(x_mean=1.0, y_mean=2.0, pos_std=3.0, v_std=0.5, omega_std=0.2)
    return save_artifact(
        PINCoDE(ModelConfig(n_robots=2, ae_hidden=8, field_hidden=8), stats), tmp_path_factory.mktemp("reg") / "model"
    )


def test_two_processes_registering_get_distinct_versions_and_one_champion(mlflow_server, model_folder, tmp_path):
    """Pass: two processes each register and promote 2 versions against one real MLflow server at
    the same time; the 4 versions are distinct and numbered 1..4; polling the aliases throughout,
    once a champion exists it never disappears, names a registered version, and previous-champion
    never exists without it; at the end previous-champion differs from champion and the champion is
    the last version of the process that promoted it (a champion left on an earlier version, by a
    promotion lost or overwritten, fails). (A promotion moves champion before previous-champion, but
    while two overlap one can write from a stale view, so a poll can see both aliases on one version
    for a moment; counted and printed.)"""
    name = "pincode-forecaster-concurrency"
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                str(Path(__file__).with_name("registry_worker.py")),
                mlflow_server,
                name,
                str(model_folder),
                str(PER_PROCESS),
                who,
                str(tmp_path / f"{who}.json"),
            ],
            cwd=ROOT,
            stderr=open(tmp_path / f"{who}.log", "wb"),
        )
        for who in ("alice", "bob")
    ]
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
            assert PREVIOUS not in aliases, f"previous-champion without a champion: {aliases}"
            continue
        seen_champion = True
        assert aliases[CHAMPION] in versions
        transient += aliases.get(PREVIOUS) == aliases[CHAMPION]  # two promotions overlapping, one from a stale view
    assert seen_champion
    assert snapshots[-1][PREVIOUS] != snapshots[-1][CHAMPION]
    champion = tracker.champion()
    assert champion.tags["alias.by"] in ("alice", "bob")
    assert champion.version == got[champion.tags["alias.by"]][-1], f"champion {champion.version}, promoted {got}"
    print(
        f"registry: {len(versions)} versions from 2 processes, {len(snapshots)} alias polls, "
        f"{transient} polls inside a promotion (previous-champion = champion)"
    )


def test_two_processes_promoting_at_once_lose_no_version_from_the_rollback_history(
    mlflow_server, model_folder, tmp_path
):
    """Pass: two processes promote versions of their own (``PROMOTIONS`` each, in order) against one
    real MLflow server, starting at the same instant; afterwards every version either promoted is
    in ``history()`` (none lost), in each process's order; champion is the last version of one of
    the two and names the history's first entry; previous-champion names its second, differs from
    champion, and one rollback makes it champion. (While promotions overlap, a poll can see a stale
    alias, even both on one version; counted and printed, not asserted.)"""
    name = "pincode-forecaster-promotions"
    tracker = Tracker(TrackingConfig(tracking_uri=mlflow_server, model_name=name))
    run_id = tracker.start_run("promotions", {"promotions": PROMOTIONS})
    uri = log_forecaster(tracker, run_id, model_folder)
    base = tracker.register(uri, run_id, {})
    tracker.promote(base, "base champion", by="test")
    mine = {who: [tracker.register(uri, run_id, {"who": who}) for _ in range(PROMOTIONS)] for who in ("alice", "bob")}
    tracker.end_run(run_id)
    go = tmp_path / "go"
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                str(Path(__file__).with_name("registry_worker.py")),
                "promote",
                mlflow_server,
                name,
                who,
                str(tmp_path / f"{who}.json"),
                str(go),
                *mine[who],
            ],
            cwd=ROOT,
            stderr=open(tmp_path / f"{who}.log", "wb"),
        )
        for who in ("alice", "bob")
    ]
    deadline = time.monotonic() + 300
    while not all((tmp_path / f"{who}.json.ready").exists() for who in mine):
        assert all(p.poll() is None for p in procs) and time.monotonic() < deadline, "a worker died before starting"
        time.sleep(0.05)
    go.touch()
    polls = both = 0
    while any(p.poll() is None for p in procs) and time.monotonic() < deadline:
        aliases = tracker.aliases()
        polls += 1
        both += aliases.get(PREVIOUS) == aliases.get(CHAMPION)
        time.sleep(0.05)
    for who, proc in zip(mine, procs):
        assert proc.wait(timeout=60) == 0, (tmp_path / f"{who}.log").read_text()[-3000:]
        assert json.loads((tmp_path / f"{who}.json").read_text()) == mine[who]

    history = tracker.history()
    promoted = [base] + mine["alice"] + mine["bob"]
    assert set(history) == set(promoted), (
        f"lost from the rollback history: {sorted(set(promoted) - set(history), key=int)}"
    )
    for who, versions in mine.items():
        places = [history.index(v) for v in versions]
        assert places == sorted(places, reverse=True), f"{who}'s promotions out of order in {history}"
    aliases = tracker.aliases()
    assert aliases[CHAMPION] == history[0] and aliases[CHAMPION] in (mine["alice"][-1], mine["bob"][-1])
    assert aliases[PREVIOUS] == history[1] != aliases[CHAMPION]
    assert tracker.rollback("undo the last promotion") == (history[1], history[0])
    assert tracker.aliases()[CHAMPION] == history[1]
    print(
        f"registry: 2 x {PROMOTIONS} concurrent promotions, {polls} alias polls, "
        f"{both} with both aliases on one version"
    )


def test_downloaded_weights_are_checked_against_the_version_tag(model_folder, tmp_path):
    """Pass: a registered version carries ``weights_sha256`` = the artifact's hash; downloaded as
    stored it passes; after one byte of the stored weights.safetensors is flipped in the artifact
    store, downloading that version is refused with a clear error (nothing loads the weights)."""
    tracker = Tracker(
        TrackingConfig(
            tracking_uri=f"sqlite:///{tmp_path}/mlflow.db",
            artifact_location=(tmp_path / "artifacts").as_uri(),
            model_name="tamper",
        )
    )
    run_id = tracker.start_run("tamper", {"n": 1})
    version = tracker.register(log_forecaster(tracker, run_id, model_folder), run_id, {})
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
