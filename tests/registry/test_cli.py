"""`pincode registry status | promote | rollback` on a real SQLite-backed MLflow registry."""

import json
import subprocess
import sys

from click.testing import CliRunner

from pincode.cli import cli
from pincode.forecast.pyfunc import log_forecaster
from pincode.registry.tracking import CHAMPION, PREVIOUS


def run(tracker, *args):
    result = CliRunner().invoke(
        cli,
        ["registry", *args, "--tracking-uri", tracker.uri, "--model", tracker.config.model_name],
        catch_exceptions=False,
    )
    assert result.exit_code == 0, result.output
    return result.output


def test_status_promote_rollback(tracker, model_folder):
    versions = []
    for ade, verdict in ((0.5, "promote"), (0.7, "reject")):
        run_id = tracker.start_run("cli", {"x": 1})
        v = tracker.register(
            log_forecaster(tracker, run_id, model_folder),
            run_id,
            {
                "ade_m.60s": ade,
                "unicycle_ade_m.60s": 1.5,
                "dataset_id": "ds-cli",
                "gate.verdict": verdict,
                "gate.reason": f"r{ade}",
            },
        )
        versions.append(v)
    v1, v2 = versions
    tracker.promote(v1, "gate says so")

    out = run(tracker, "status")
    assert tracker.config.model_name in out and "0.500" in out and "0.700" in out and "reject" in out
    data = json.loads(run(tracker, "status", "--json", "-"))
    rows = {r["version"]: r for r in data["versions"]}
    assert rows[v1]["aliases"] == [CHAMPION] and rows[v2]["aliases"] == ["challenger"]
    assert rows[v2]["ade_m_60s"] == 0.7 and rows[v2]["unicycle_ade_m_60s"] == 1.5 and rows[v2]["verdict"] == "reject"

    out = run(tracker, "promote", v2, "--reason", "manual override for the test")
    assert f"champion: v{v2}" in out
    assert tracker.aliases()[CHAMPION] == v2 and tracker.aliases()[PREVIOUS] == v1
    assert tracker.version(v2).tags["alias.reason"] == "manual override for the test"

    run(tracker, "rollback", "--reason", "undo")
    assert tracker.aliases()[CHAMPION] == v1 and tracker.aliases()[PREVIOUS] == v2


def test_unknown_version_is_a_one_line_error(tracker):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pincode",
            "registry",
            "promote",
            "42",
            "--reason",
            "x",
            "--tracking-uri",
            tracker.uri,
            "--model",
            tracker.config.model_name,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and f"error: registry: {tracker.config.model_name} has no version '42'" in proc.stderr


def test_status_reads_the_model_name_of_the_profile(tracker, tmp_path):
    profile = tmp_path / "p.toml"
    profile.write_text(f'extends = "demo"\n[tracking]\nmodel_name = "{tracker.config.model_name}"\n')
    args = ["registry", "status", "--tracking-uri", tracker.uri, "--json", "-"]
    result = CliRunner().invoke(cli, [*args, "--profile", str(profile)], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["model"] == tracker.config.model_name
    demo = CliRunner().invoke(cli, args, catch_exceptions=False)  # the default profile, demo
    assert json.loads(demo.output)["model"] == "pincode-forecaster-demo"
