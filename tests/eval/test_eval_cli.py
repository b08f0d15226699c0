"""``pincode evaluate`` end to end on a tiny dataset folder: JSON, report, errors."""

from __future__ import annotations

import json

import pytest
from eval_fleet import synthetic_batches, write_fake_dataset

from pincode.baselines.artifact import save_baseline
from pincode.baselines.registry import build_learned
from pincode.baselines.spec import NetSpec
from pincode.cli import main


@pytest.fixture
def dataset(tmp_path):
    return write_fake_dataset(
        tmp_path / "ds", synthetic_batches(n_windows=8, seed=1), synthetic_batches(n_windows=6, seed=2)
    )


def _run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
        raise SystemExit(0)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def test_evaluate_writes_json_and_report(dataset, tmp_path, capsys):
    save_baseline(build_learned(NetSpec(name="lstm", width=4)), tmp_path / "runs" / "lstm" / "model")
    save_baseline(build_learned(NetSpec(name="gru", width=4)), tmp_path / "runs" / "gru" / "model")
    code, out, err = _run(
        [
            "evaluate",
            "--split",
            "val",
            "--stride",
            "1",
            "--model",
            str(tmp_path / "runs"),
            "--dataset",
            str(dataset),
            "--baselines",
            "unicycle,cv,lstm",
            "--horizons",
            "5,10,30",
            "--json",
            str(tmp_path / "e.json"),
            "--report",
            str(tmp_path / "rep"),
            "--quiet",
        ],
        capsys,
    )
    assert code == 0, err
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["dataset"] == "fake-ds" and doc["windows"] == 6 and doc["horizons_s"] == [5, 10, 30]
    assert list(doc["models"]) == ["lstm", "unicycle", "constant_velocity"]  # gru was not asked for
    assert "unicycle" in out and "ADE@30s" in out
    assert (tmp_path / "rep" / "table_baselines.md").is_file() and (tmp_path / "rep" / "trajectories.png").is_file()


def test_evaluate_refuses_long_horizons_and_missing_baselines(dataset, tmp_path, capsys):
    code, _, err = _run(
        ["evaluate", "--split", "val", "--dataset", str(dataset), "--baselines", "unicycle", "--horizons", "5,60"],
        capsys,
    )
    assert code == 1 and "error: horizon(s) 60 s are longer than the dataset's 30 s windows" in err  # DataError
    code, _, err = _run(
        ["evaluate", "--split", "val", "--dataset", str(dataset), "--baselines", "tcn", "--horizons", "5"], capsys
    )
    assert code == 2 and "no trained tcn" in err
    code, _, err = _run(["evaluate", "--split", "val", "--dataset", str(dataset), "--baselines", "rnn"], capsys)
    assert code == 2 and "unknown baseline 'rnn'" in err
    code, _, err = _run(
        ["evaluate", "--split", "val", "--dataset", str(dataset), "--model", "models:/x", "--horizons", "5"], capsys
    )
    assert code == 2 and "neither a folder nor models:/NAME/VERSION" in err
    code, _, err = _run(
        ["evaluate", "--split", "val", "--dataset", str(dataset), "--model", str(tmp_path / "none"), "--horizons", "5"],
        capsys,
    )
    assert code == 1 and "does not exist" in err  # a DataError: exit status 1


def test_default_horizons_need_the_profile_horizons_to_fit(dataset, capsys):
    code, _, err = _run(
        ["evaluate", "--split", "val", "--dataset", str(dataset), "--baselines", "unicycle", "--quiet"], capsys
    )
    assert code == 1 and "60 s are longer than the dataset's 30 s windows" in err  # a DataError: exit 1


def test_evaluate_refuses_a_missing_test_split_by_name(dataset, capsys):
    code, _, err = _run(["evaluate", "--dataset", str(dataset), "--baselines", "unicycle", "--horizons", "5"], capsys)
    assert code == 2 and "no 'test' split" in err and "test_fraction" in err
