"""The stages end to end on a tiny synthetic dataset folder, through the library and the CLI."""

import json

import pytest
import torch
from click.testing import CliRunner

from pincode.cli.train import command
from pincode.core.errors import ConfigError, DataError
from pincode.model.artifact import load_artifact
from pincode.settings import Settings, overridden
from pincode.train.logger import MemoryLogger
from pincode.train.selection import select_stage
from pincode.train.stage_config import StageConfig
from pincode.train.stages import train_autoencoder, train_cde, train_curriculum
from tests.model.synthetic import write_dataset


def _in_bf16(stage: StageConfig) -> StageConfig:
    return StageConfig(stage.model, overridden(stage.train, precision="bf16"))


PROFILE = """
[model]
layout = "{layout}"
latent_per_robot = 4
ae_hidden = 16
ae_layers = 3
field_hidden = 16
field_hidden_layers = 2
zero_init_field = true
time_scale_s = 20.0

[train]
eval_every = 3
eval_windows = 8
horizon_s = 10
curriculum_horizons_s = [20, 40]
ae_horizon_s = 40

[train.cde]
epochs = 2
batch_size = 8

[train.curriculum]
epochs = 1
batch_size = 8

[train.autoencoder]
lr = 3e-3
epochs = 3
batch_size = 8
"""


@pytest.fixture()
def setup(tmp_path):
    dataset = write_dataset(tmp_path / "ds", n_train=16, n_val=8, n_robots=3, window_s=40)
    (tmp_path / "tiny.toml").write_text(PROFILE.format(layout="per_robot"))
    return dataset, tmp_path / "tiny.toml", tmp_path / "run"


def test_stages_write_their_folders_metrics_and_artifacts(setup):
    dataset, profile, out = setup
    config = Settings.load(profile).stage
    logger = MemoryLogger()
    ae = train_autoencoder(dataset, config, out, logger=logger)
    assert ae.stage == "ae" and ae.steps > 0 and "recon_m" in ae.metrics
    assert (out / "ae/checkpoint.pt").is_file() and (out / "ae/metrics.json").is_file()
    cde = train_cde(dataset, config, out, logger=logger)
    assert cde.stage == "cde_10" and cde.steps == 4
    assert {"ade_m@5", "ade_m@10", "unicycle_ade_m@10", "pred", "uni", "acc"} <= set(cde.metrics)
    model = load_artifact(out / "model")
    assert model.config.layout == "per_robot" and model.config.n_robots == 3
    # the CDE stage kept the autoencoder it was given
    ae_model = load_artifact(out / "ae/model")
    for (k, a), b in zip(model.autoencoder.state_dict().items(), ae_model.autoencoder.state_dict().values()):
        assert torch.equal(a, b), k
    cur = train_curriculum(dataset, config, out, logger=logger)
    assert [s.stage for s in cur.stages] == ["curriculum_20", "curriculum_40"]
    assert "ade_m@40" in cur.metrics
    # every forecasting stage reports the selection horizon (the CDE stage's 10 s here), so they compare
    assert all("ade_m@10" in s.metrics for s in (cde, *cur.stages))
    chosen = select_stage([cde.to_dict(), *(s.to_dict() for s in cur.stages)], config.train.selection_horizon_s)
    best = min((cde, *cur.stages), key=lambda s: s.metrics["ade_m@10"])
    assert chosen.stage == best.stage and chosen.artifact == str(best.artifact)
    assert any(k.startswith("curriculum_40/") for _, m in logger.metrics for k in m)
    assert "cde_10/model" in logger.params
    # resume skips finished stages and returns their results
    again = train_cde(dataset, config, out, resume=True)
    assert again.steps == cde.steps and again.metrics == cde.metrics


def test_cde_without_autoencoder_is_a_clear_error(setup):
    dataset, profile, out = setup
    with pytest.raises(DataError, match="pincode train ae"):
        train_cde(dataset, Settings.load(profile).stage, out)


def test_cli_trains_both_layouts_with_json_output(setup, tmp_path):
    dataset, profile, out = setup
    runner = CliRunner()
    for layout in ("joint", "per_robot"):
        target = tmp_path / layout
        for stage in ("ae", "cde"):
            done = runner.invoke(
                command,
                [
                    stage,
                    "--dataset",
                    str(dataset),
                    "--profile",
                    str(profile),
                    "--out",
                    str(target),
                    "--layout",
                    layout,
                    "--max-steps",
                    "2",
                    "--json",
                    "-",
                    "--quiet",
                ],
            )
            assert done.exit_code == 0, done.output
            result = json.loads(done.output)
            assert result["steps"] == 2
        assert load_artifact(target / "model").config.layout == layout
    # the curriculum command says which stage the profile's rule makes the run's model
    done = runner.invoke(
        command,
        [
            "curriculum",
            "--dataset",
            str(dataset),
            "--profile",
            str(profile),
            "--out",
            str(tmp_path / "per_robot"),
            "--max-steps",
            "1",
            "--quiet",
        ],
    )
    assert done.exit_code == 0, done.output
    line = next(x for x in done.output.splitlines() if x.startswith("model of this run: "))
    assert "has the lowest validation ADE at 10 s" in line and "cde_10" in line and "curriculum_40" in line


def test_implausible_dataset_stats_are_refused(setup):
    dataset, profile, out = setup
    manifest = json.loads((dataset / "manifest.json").read_text())
    manifest["stats"]["v_std"] = 5805.0  # what an exploding resampling spline produced
    (dataset / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DataError, match="v_std = 5805 m/s"):
        train_autoencoder(dataset, Settings.load(profile).stage, out)


AVX2_CPUINFO = "model name\t: AMD EPYC\nflags\t\t: fpu sse2 avx2 fma\n"
BF16_CPUINFO = "model name\t: AMD EPYC\nflags\t\t: fpu sse2 avx2 fma avx512f avx512_bf16\n"


def test_bf16_is_refused_on_a_cpu_without_native_bf16_before_any_training(setup, monkeypatch):
    """Emulated bf16 is many times slower than fp32: the stage says so and writes nothing."""
    from pincode.core import cpu

    dataset, profile, out = setup
    monkeypatch.setattr(cpu, "_cpuinfo_text", lambda: AVX2_CPUINFO)
    config = _in_bf16(Settings.load(profile).stage)
    with pytest.raises(ConfigError, match=r"precision = 'bf16' on a CPU whose bf16 is unsupported on this CPU \(no "):
        train_autoencoder(dataset, config, out)
    assert not (out / "ae" / "metrics.json").exists()
    result = CliRunner().invoke(
        command, ["ae", "--dataset", str(dataset), "--out", str(out), "--profile", str(profile), "--precision", "bf16"]
    )
    assert result.exit_code != 0 and "use precision = 'fp32'" in (result.output + str(result.exception))


def test_bf16_trains_where_the_cpu_has_native_bf16_and_fp32_anywhere(setup, monkeypatch):
    from pincode.core import cpu
    from pincode.train.precision import require_native_precision

    dataset, profile, out = setup
    monkeypatch.setattr(cpu, "_cpuinfo_text", lambda: AVX2_CPUINFO)
    require_native_precision("fp32", "cpu")
    require_native_precision("bf16", "cuda:0")  # GPUs are not the CPU flags' business
    monkeypatch.setattr(cpu, "_cpuinfo_text", lambda: BF16_CPUINFO)
    ae = train_autoencoder(dataset, _in_bf16(Settings.load(profile).stage), out)
    assert ae.steps > 0 and (out / "ae" / "metrics.json").exists()
