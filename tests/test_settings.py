"""``pincode.settings``: one profile read once into every section, as each section loads on its own."""

import json
import subprocess
import sys

import pytest

from pincode.core.config import load_section
from pincode.core.errors import ConfigError
from pincode.data.config import DatasetConfig
from pincode.eval.config import EvalConfig
from pincode.model.config import ModelConfig
from pincode.registry.gates import GateConfig
from pincode.settings import DataPaths, Settings, overridden
from pincode.train.config import TrainConfig
from tests.flows.tiny import write_profile


@pytest.mark.parametrize("profile", ["demo", "bench", "paper"])
def test_settings_equal_the_sections_loaded_one_by_one(profile):
    s = Settings.load(profile)
    assert s.dataset == load_section(profile, "dataset", DatasetConfig)
    assert s.evaluate == load_section(profile, "evaluate", EvalConfig)
    assert s.gates == load_section(profile, "gates", GateConfig)
    assert s.stage.model == load_section(profile, "model", ModelConfig)
    assert s.stage.train == load_section(profile, "train", TrainConfig)
    assert s.dataset_for("2026-01-05", "2026-01-07") == load_section(
        profile, "dataset", DatasetConfig, start="2026-01-05", end="2026-01-07"
    )
    assert s.dataset_for() is s.dataset
    whole = s.whole_config()
    assert set(whole) == {"profile", "ingest", "dataset", "model", "train", "evaluate", "gates"}
    assert whole["train"]["cde"]["lr"] == s.stage.train.cde.lr


def test_gate_horizons_join_the_evaluation_the_curriculum_and_the_gate(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(
        'extends = "demo"\n[evaluate]\nhorizons_s = [5, 30]\ncurriculum_horizons_s = [120]\n[gates]\nhorizon_s = 45\n'
    )
    assert Settings.load(path).gate_horizons_s() == [5, 30, 45, 120]


def test_a_bad_key_in_any_section_fails_at_load_naming_the_section_and_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('extends = "demo"\n[gates]\nhorizon_z = 60\n')
    with pytest.raises(ConfigError, match=r"\[gates\].*horizon_z"):
        Settings.load(path)
    with pytest.raises(ConfigError, match="does not exist"):
        Settings.load(tmp_path / "missing.toml")


def test_overrides_replace_only_given_fields_and_validate_again():
    cfg = Settings.load("demo").evaluate
    assert overridden(cfg, stride=None, split=None) is cfg
    assert overridden(cfg, stride=3).stride == 3 and overridden(cfg, stride=3).split == cfg.split
    with pytest.raises(ConfigError, match="stride"):
        overridden(cfg, stride=0)


def test_data_paths_name_the_folders_below_the_root(tmp_path):
    paths = DataPaths(tmp_path)
    assert (paths.lake, paths.datasets, paths.runs, paths.retrains) == (
        tmp_path / "lake",
        tmp_path / "datasets",
        tmp_path / "runs",
        tmp_path / "retrains",
    )


@pytest.mark.parametrize("profile", ["demo", "bench", "paper", "production", "tiny"])
def test_plain_settings_survive_json_and_rebuild_the_same_settings(profile, tmp_path):
    s = Settings.load(write_profile(tmp_path / "tiny.toml") if profile == "tiny" else profile)
    plain = json.loads(json.dumps(s.to_plain()))
    back = Settings.from_plain(plain)
    assert back == s
    assert isinstance(back.stage.train.curriculum_horizons_s, tuple) and isinstance(back.evaluate.horizons_s, tuple)
    assert plain["profile"] == s.profile and plain["train"]["cde"]["batch_size"] == s.stage.train.cde.batch_size
    assert {k: plain[k] for k in s.whole_config()} == json.loads(json.dumps(s.whole_config()))


def test_plain_settings_with_a_bad_section_key_or_value_fail_naming_it():
    plain = Settings.load("demo").to_plain()
    with pytest.raises(ConfigError, match="profile"):
        Settings.from_plain({k: v for k, v in plain.items() if k != "profile"})
    with pytest.raises(ConfigError, match="unknown section.*gatez"):
        Settings.from_plain({**plain, "gatez": {}})
    with pytest.raises(ConfigError, match=r"\[gates\].*horizon_z"):
        Settings.from_plain({**plain, "gates": {**plain["gates"], "horizon_z": 60}})
    with pytest.raises(ConfigError, match=r"\[train.cde\].*batch_size"):
        Settings.from_plain({**plain, "train": {**plain["train"], "cde": {**plain["train"]["cde"], "batch_size": 0}}})


def test_importing_settings_loads_no_heavy_library():
    """A profile's settings are plain config (an ingest task's cache key builds them): no torch, MLflow, DuckDB."""
    heavy = ("torch", "mlflow", "duckdb", "pandas", "pyarrow", "prefect")
    code = f"import sys\nimport pincode.settings\nprint(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"


def test_a_resolved_settings_file_loads_back_the_same_settings_and_a_bad_one_names_the_file(tmp_path):
    from pincode.settings import write_resolved

    settings = Settings.load(write_profile(tmp_path / "tiny.toml", steps=2, ae_steps=2))
    path = write_resolved(settings, tmp_path / "run" / "resolved.json")
    assert Settings.load(path) == settings and Settings.load(str(path)).profile == settings.profile
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="bad.json"):
        Settings.load(tmp_path / "bad.json")
    with pytest.raises(ConfigError, match="missing.json"):
        Settings.load(tmp_path / "missing.json")
