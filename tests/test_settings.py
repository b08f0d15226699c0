"""``pincode.settings``: one profile read once into every section, as each section loads on its own."""

import pytest

from pincode.core.config import load_section
from pincode.core.errors import ConfigError
from pincode.data.config import DatasetConfig
from pincode.eval.config import EvalConfig
from pincode.registry.gates import GateConfig
from pincode.settings import DataPaths, Settings, overridden
from pincode.train.stages import load_stage_config


@pytest.mark.parametrize("profile", ["demo", "bench", "paper"])
def test_settings_equal_the_sections_loaded_one_by_one(profile):
    s = Settings.load(profile)
    assert s.dataset == load_section(profile, "dataset", DatasetConfig)
    assert s.evaluate == load_section(profile, "evaluate", EvalConfig)
    assert s.gates == load_section(profile, "gates", GateConfig)
    assert s.stage == load_stage_config(profile)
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
