"""The model artifact: safetensors + config.json, rebuilt from code, checked by SHA-256."""

import json

import pytest
import torch

from pincode.core.errors import DataError
from pincode.core.stats import NormStats
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE

STATS = NormStats(x_mean=10.0, y_mean=5.0, pos_std=8.0, v_std=0.5, omega_std=0.2)


@pytest.mark.parametrize("kw", [{"layout": "joint", "n_robots": 2}, {"layout": "per_robot", "interaction": True}])
def test_round_trip_gives_the_same_forecasts(tmp_path, kw):
    torch.manual_seed(0)
    model = PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8, **kw), STATS)
    folder = save_artifact(model, tmp_path / "model", extra={"stage": "test"})
    assert sorted(p.name for p in folder.iterdir()) == ["config.json", "weights.safetensors"]
    document = json.loads((folder / "config.json").read_text())
    assert document["model"]["layout"] == kw["layout"]
    assert document["stats"]["pos_std"] == 8.0
    assert len(document["weights_sha256"]) == 64 and "git_commit" in document["code_version"]
    loaded = load_artifact(folder)
    assert loaded.config == model.config and loaded.name == model.name
    x, c = torch.randn(3, 2, 3), torch.rand(3, 2, 5, 2)
    assert torch.equal(loaded.forecast(x, c, 1.0), model.eval().forecast(x, c, 1.0))


def test_tampered_weights_and_missing_files_are_refused(tmp_path):
    folder = save_artifact(PINCoDE(ModelConfig(ae_hidden=4, field_hidden=4), STATS), tmp_path / "m")
    data = bytearray((folder / "weights.safetensors").read_bytes())
    data[-1] ^= 0xFF
    (folder / "weights.safetensors").write_bytes(bytes(data))
    with pytest.raises(DataError, match="SHA-256"):
        load_artifact(folder)
    with pytest.raises(DataError, match="config.json not found"):
        load_artifact(tmp_path / "nothing")


def test_non_finite_weights_are_not_saved(tmp_path):
    model = PINCoDE(ModelConfig(ae_hidden=4, field_hidden=4), STATS)
    with torch.no_grad():
        model.vector_field.net[0].weight[0, 0] = float("nan")
    with pytest.raises(DataError, match="non-finite"):
        save_artifact(model, tmp_path / "m")
    assert not (tmp_path / "m").exists()
