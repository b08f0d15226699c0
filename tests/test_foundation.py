"""Foundation: config loading, atomic writes, the CLI shell, the typed batch."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest
import torch

from pincode.core.atomic import atomic_path, replace_dir_atomic, write_text_atomic
from pincode.core.config import PROFILES, from_mapping, load_profile, require
from pincode.core.errors import ConfigError
from pincode.data.batch import WindowBatch


@dataclasses.dataclass(frozen=True)
class _Example:
    """A config for the tests."""

    width: int = 4
    """Hidden width."""
    horizons: tuple[int, ...] = (5, 10)
    """Horizons in seconds."""

    def __post_init__(self) -> None:
        require(self.width > 0, f"width must be > 0, got {self.width}")


def test_from_mapping_builds_and_converts_lists_to_tuples():
    cfg = from_mapping(_Example, {"width": 8, "horizons": [1, 2]}, "test")
    assert cfg == _Example(width=8, horizons=(1, 2))


def test_from_mapping_rejects_unknown_keys_by_name():
    with pytest.raises(ConfigError, match="unknown key\\(s\\) widht"):
        from_mapping(_Example, {"widht": 8}, "profile demo [model]")


def test_validation_error_names_where():
    with pytest.raises(ConfigError, match="profile demo \\[model\\]: width must be > 0, got 0"):
        from_mapping(_Example, {"width": 0}, "profile demo [model]")


@pytest.mark.parametrize("profile", PROFILES)
def test_every_profile_parses(profile):
    assert "simulate" in load_profile(profile)


def test_unknown_profile_is_a_clear_error():
    with pytest.raises(ConfigError, match="unknown profile 'nope'"):
        load_profile("nope")


def test_atomic_write_leaves_old_content_on_failure(tmp_path):
    target = tmp_path / "a.txt"
    write_text_atomic(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_replace_dir_atomic_swaps_folders(tmp_path):
    final, staged = tmp_path / "day", tmp_path / "stage"
    final.mkdir()
    (final / "old.parquet").write_text("old")
    staged.mkdir()
    (staged / "new.parquet").write_text("new")
    replace_dir_atomic(staged, final)
    assert sorted(p.name for p in final.iterdir()) == ["new.parquet"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["day"]


def test_window_batch_prefix_and_shape_checks():
    batch = WindowBatch(torch.zeros(2, 3, 11, 3), torch.zeros(2, 3, 11, 2), torch.arange(2))
    assert batch.horizon_s == 10
    assert batch.prefix(5).poses.shape == (2, 3, 6, 3)
    with pytest.raises(ValueError, match="longer than"):
        batch.prefix(11)
    with pytest.raises(ValueError, match="controls must be"):
        WindowBatch(torch.zeros(2, 3, 11, 3), torch.zeros(2, 3, 10, 2), torch.arange(2))


def test_cli_help_runs():
    out = subprocess.run([sys.executable, "-m", "pincode", "--help"], capture_output=True, text=True, check=True)
    assert "pincode" in out.stdout


def test_a_profile_extends_another_key_by_key(tmp_path):
    child = tmp_path / "child.toml"
    child.write_text('extends = "demo"\n[gates]\nmax_ade_m = 0.5\n[evaluate.learned]\nlayers = 3\n')
    base, doc = load_profile("demo"), load_profile(child)
    assert doc["gates"] == {**base["gates"], "max_ade_m": 0.5} and doc["model"] == base["model"]
    assert doc["evaluate"]["learned"]["layers"] == 3 and doc["evaluate"]["horizons_s"] == base["evaluate"]["horizons_s"]
    assert "extends" not in doc
    loop = tmp_path / "loop.toml"
    loop.write_text('extends = "loop.toml"\n')
    with pytest.raises(ConfigError, match="makes a cycle"):
        load_profile(loop)
