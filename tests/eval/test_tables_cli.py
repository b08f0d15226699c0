"""``pincode evaluate --tables`` end to end on a tiny trained run: every model trained, every table written."""

from __future__ import annotations

import json

import pytest

from pincode.cli import main
from tests.flows.tiny import write_profile, write_source


def _cli(argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
        raise SystemExit(0)
    assert exc.value.code == 0, argv


def test_tables_from_one_command_on_a_tiny_trained_run(tmp_path, capsys):
    profile = str(write_profile(tmp_path / "tiny.toml", steps=2, ae_steps=2))
    source = write_source(tmp_path / "source", robots=3, minutes=12)
    lake, out, run = tmp_path / "lake", tmp_path / "ds", tmp_path / "run"
    _cli(["ingest", str(source), "--lake", str(lake), "--profile", profile])
    _cli(["dataset", "build", "--lake", str(lake), "--out", str(out), "--profile", profile, "--quiet"])
    (dataset,) = [p for p in out.iterdir() if not p.name.startswith(".")]
    manifest = json.loads((dataset / "manifest.json").read_text())
    assert manifest["splits"]["test"]["days"] == ["2026-01-07"]
    assert (dataset / "calibration.json").is_file()  # stored with the dataset's statistics
    for stage in ("ae", "cde", "curriculum"):
        _cli(["train", stage, "--dataset", str(dataset), "--out", str(run), "--profile", profile, "--quiet"])
    results = tmp_path / "results.md"
    capsys.readouterr()
    _cli(
        [
            "evaluate",
            "--model",
            str(run),
            "--dataset",
            str(dataset),
            "--baselines",
            "all",
            "--baselines-dir",
            str(run / "baselines"),
            "--train-missing",
            "--train-ablations",
            "--json",
            str(tmp_path / "e.json"),
            "--tables",
            str(results),
            "--profile",
            profile,
            "--quiet",
        ]
    )
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["split"] == "test" and doc["split_days"] == ["2026-01-07"]
    names = set(doc["models"])
    expected = {
        "pincode",
        "pincode_per_robot",
        "unicycle",
        "calibrated_unicycle",
        "calibrated_unicycle_per_robot",
        "constant_velocity",
        "gru",
        "lstm",
        "tcn",
        "transformer",
        "pincode_no_physics",
        "node_no_controls",
    }
    assert expected <= names, expected - names
    assert doc["uncertainty"]["n_blocks"] >= 2
    ref = doc["models"][doc["uncertainty"]["reference"]]
    for name, m in doc["models"].items():  # every scored model and horizon has a resampled interval
        assert set(m["ade_ci_m"]) == set(m["ade_m"]), name
        for h, (lo, hi) in m["ade_ci_m"].items():
            # the blocks' errors differ, so the draws spread: a strict interval around the point,
            # not [ade, ade] (what no resampling, or one block drawn every time, gives)
            assert lo < m["ade_m"][h] < hi and hi - lo > 1e-3 * m["ade_m"][h], (name, h, lo, hi)
        if m is not ref:  # paired with the reference: the point figures are those of the two ADEs
            for h, ade in m["ade_m"].items():
                assert m["diff_to_reference_m"][h] == pytest.approx(ade - ref["ade_m"][h]), (name, h)
                assert m["ratio_to_reference"][h] == pytest.approx(ade / ref["ade_m"][h]), (name, h)
                lo, hi = m["diff_to_reference_ci_m"][h]
                assert lo <= m["diff_to_reference_m"][h] <= hi and lo < hi, (name, h)
    assert "60" not in doc["models"]["gru"]["ade_m"]  # trained at 20 s: not scored at 40/60 s
    text = results.read_text()
    for heading in ("Table I", "Table II", "Curriculum", "Moving and standing"):
        assert heading in text, heading
    assert text.count("<!-- results:tiny begin -->") == 1 and "--tables" in text
