"""``TrainConfig``: one ``Schedule`` per stage kind from ``[train.*]`` sub-tables, the old flat keys
accepted with a warning for one release, and ``LoopSettings`` built from a schedule."""

from __future__ import annotations

import dataclasses
import warnings

import pytest

from pincode.core.config import PROFILES, load_section
from pincode.core.errors import ConfigError
from pincode.train.config import LoopSettings, Schedule, TrainConfig

SHARED = """
[train]
eval_every = 7
seed = 3
precision = "bf16"
clip_norm = 2.0
"""
SCHEDULES = {
    "cde": Schedule(lr=2e-3, lr_min=3e-6, epochs=20, max_steps=100, batch_size=128),
    "curriculum": Schedule(lr=1e-4, lr_min=3e-6, epochs=1, max_steps=10, batch_size=128),
    "autoencoder": Schedule(lr=3e-3, lr_min=3e-6, epochs=5, max_steps=300, batch_size=4),
}
NESTED = SHARED + "".join(
    f"[train.{name}]\n" + "".join(f"{k} = {v!r}\n" for k, v in dataclasses.asdict(schedule).items())
    for name, schedule in SCHEDULES.items()
)

FLAT = (
    SHARED
    + """lr = 2e-3
lr_min = 3e-6
batch_size = 128
epochs = 20
max_steps = 100
curriculum_epochs = 1
curriculum_max_steps = 10
curriculum_lr = 1e-4
ae_lr = 3e-3
ae_epochs = 5
ae_max_steps = 300
ae_batch_size = 4
"""
)


def _load(tmp_path, text: str, name: str = "p.toml") -> TrainConfig:
    path = tmp_path / name
    path.write_text(text)
    return load_section(path, "train", TrainConfig)


def test_defaults_are_the_previous_flat_defaults():
    tc = TrainConfig()
    assert tc.cde == Schedule(lr=3e-4, lr_min=3e-7, epochs=10, max_steps=0, batch_size=64)
    assert tc.curriculum == Schedule(lr=1e-4, lr_min=3e-7, epochs=2, max_steps=0, batch_size=64)
    assert tc.autoencoder == Schedule(lr=1e-3, lr_min=3e-7, epochs=20, max_steps=0, batch_size=64)


def test_sub_tables_build_one_schedule_per_stage_kind(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tc = _load(tmp_path, NESTED)
    assert {name: getattr(tc, name) for name in SCHEDULES} == SCHEDULES
    assert (tc.eval_every, tc.seed, tc.precision, tc.clip_norm) == (7, 3, "bf16", 2.0)


def test_a_partial_sub_table_keeps_that_stage_kinds_defaults(tmp_path):
    tc = _load(tmp_path, "[train.curriculum]\nmax_steps = 5\n")
    assert tc.curriculum == Schedule(lr=1e-4, lr_min=3e-7, epochs=2, max_steps=5, batch_size=64)
    assert tc.autoencoder == TrainConfig().autoencoder


def test_old_flat_keys_load_the_same_config_with_a_warning_naming_the_new_key(tmp_path):
    with pytest.warns(DeprecationWarning) as caught:
        flat = _load(tmp_path, FLAT)
    assert flat == _load(tmp_path, NESTED, "nested.toml")
    messages = [str(w.message) for w in caught]
    assert any("'curriculum_lr' is deprecated" in m and "[train.curriculum] lr" in m for m in messages)
    assert any("'ae_max_steps' is deprecated" in m and "[train.autoencoder] max_steps" in m for m in messages)
    assert any(
        "'batch_size' is deprecated" in m and "[train.cde] batch_size and [train.curriculum] batch_size" in m
        for m in messages
    )


def test_the_old_shared_lr_min_is_capped_at_each_stages_lr_as_before(tmp_path):
    with pytest.warns(DeprecationWarning):
        tc = _load(tmp_path, "[train]\nlr = 1e-2\nlr_min = 5e-4\n")
    assert (tc.cde.lr_min, tc.curriculum.lr_min, tc.autoencoder.lr_min) == (5e-4, 1e-4, 5e-4)


@pytest.mark.parametrize("profile", PROFILES)
def test_the_shipped_profiles_use_the_sub_tables(profile):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        load_section(profile, "train", TrainConfig)


def test_an_unknown_key_in_a_sub_table_names_the_file_the_table_and_the_key(tmp_path):
    with pytest.raises(ConfigError, match=r"\[train\.cde\]: unknown key\(s\) lrr \(in .*p\.toml\)"):
        _load(tmp_path, "[train.cde]\nlrr = 1e-3\n")


def test_a_bad_schedule_value_names_its_sub_table(tmp_path):
    with pytest.raises(ConfigError, match=r"\[train\.autoencoder\]: lr_min: must be in \[0, lr=0.001\], got 0.01"):
        _load(tmp_path, "[train.autoencoder]\nlr_min = 1e-2\n")
    with pytest.raises(ConfigError, match="batch_size: must be >= 1, got 0"):
        Schedule(batch_size=0)


def test_nested_overrides_win_key_by_key(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(NESTED)
    tc = load_section(path, "train", TrainConfig, cde={"max_steps": 5, "epochs": None}, precision=None)
    assert tc.cde == Schedule(lr=2e-3, lr_min=3e-6, epochs=20, max_steps=5, batch_size=128)
    assert tc.precision == "bf16"


def test_loop_settings_are_a_schedule_plus_the_shared_fields():
    tc = TrainConfig(clip_norm=2.0, precision="bf16", eval_every=7, seed=3)
    assert LoopSettings.from_schedule(tc.autoencoder, tc) == LoopSettings(
        lr=1e-3, lr_min=3e-7, epochs=20, max_steps=0, clip_norm=2.0, precision="bf16", eval_every=7, seed=3
    )
    with pytest.raises(ConfigError, match="precision: 'fp16' is not one of fp32, bf16"):
        LoopSettings(precision="fp16")
