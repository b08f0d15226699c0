"""Exit status of every command, in-process through ``pincode.cli.main``: 2 for a usage error (click's,
a ``ConfigError``), 1 for a data error (``DataError``), with one ``error: ...`` line on stderr."""

from __future__ import annotations

import json

import pytest

from pincode.cli import EXIT_DATA, EXIT_USAGE, SUBCOMMANDS, main


def _status(argv: list[str]) -> int:
    try:
        main(argv)
    except SystemExit as done:
        return int(done.code or 0)
    return 0


USAGE = {  # command -> argv with a usage error
    "simulate": ["simulate", "--no-such-option"],
    "ingest": ["ingest"],  # SOURCE missing
    "sql": ["sql", "--format", "xml"],
    "dataset build": ["dataset", "build", "--no-such-option"],
    "dataset resample": ["dataset", "resample", "--no-such-option"],
    "dataset verify": ["dataset", "verify"],
    "train ae": ["train", "ae", "--no-such-option"],
    "train cde": ["train", "cde", "--dataset", "/nonexistent"],
    "evaluate": ["evaluate", "--no-such-option"],
    "forecast": ["forecast", "--no-such-option"],
    "registry status": ["registry", "status", "--no-such-option"],
    "bench inference": ["bench", "inference", "--batch", "0", "--quick"],
    "bench forecast": ["bench", "forecast", "--no-such-option"],
}


def test_every_command_is_covered():
    assert {argv.split()[0] for argv in USAGE} == set(SUBCOMMANDS)


@pytest.mark.parametrize("name", sorted(USAGE))
def test_a_usage_error_exits_2(name, capsys):
    assert _status(USAGE[name]) == EXIT_USAGE == 2
    assert "rror" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--out", "sim", "--profile", "no-such-profile"],
        ["ingest", "src", "--profile", "no-such-profile"],
        ["registry", "status", "--profile", "no-such-profile"],
    ],
)
def test_a_config_error_exits_2(argv, capsys):
    assert _status(argv) == EXIT_USAGE
    assert capsys.readouterr().err.startswith("error: --profile: unknown profile 'no-such-profile'")


def test_data_errors_exit_1(tmp_path, capsys):
    missing = str(tmp_path / "missing")
    cases = [
        ["ingest", missing, "--lake", str(tmp_path / "lake")],
        ["sql", "select 1", "--lake", missing],
        ["dataset", "build", "--lake", str(tmp_path), "--out", str(tmp_path / "ds")],
        ["dataset", "resample", "--lake", str(tmp_path)],
        ["train", "cde", "--dataset", str(tmp_path), "--out", str(tmp_path / "run")],
    ]
    for argv in cases:
        assert _status(argv) == EXIT_DATA == 1, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, (argv, err)


def test_json_dash_is_stdout_alone(tmp_path, capsys):
    assert _status(["simulate", "--out", str(tmp_path / "sim"), "--robots", "2", "--days", "1", "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["rows"] > 0
    source = str(tmp_path / "sim" / "poses")
    assert _status(["ingest", source, "--lake", str(tmp_path / "lake"), "--quiet", "--json", "-"]) == 0
    ingested = json.loads(capsys.readouterr().out)
    assert _status(["sql", "select count(*) as n from poses", "--lake", str(tmp_path / "lake"), "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out) == [{"n": ingested["rows_kept"]}]
    out = tmp_path / "q" / "rows.json"
    assert _status(["sql", "select 1 as one", "--lake", str(tmp_path / "lake"), "--json", str(out)]) == 0
    assert json.loads(out.read_text()) == [{"one": 1}] and "one" in capsys.readouterr().out
