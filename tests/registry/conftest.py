"""A real MLflow tracking store (SQLite in a temp folder, local artifact root), one per session.

Each test module gets its own registered-model name, so modules do not see each other's versions.
"""

import pytest

from pincode.registry.config import TrackingConfig
from pincode.registry.tracking import Tracker


@pytest.fixture(scope="session")
def mlflow_store(tmp_path_factory):
    root = tmp_path_factory.mktemp("mlflow")
    return f"sqlite:///{root}/mlflow.db", (root / "artifacts").as_uri()


@pytest.fixture(scope="module")
def tracker(mlflow_store, request):
    uri, artifacts = mlflow_store
    name = "pincode-forecaster-" + request.module.__name__.rsplit(".", 1)[-1].replace("_", "-")
    return Tracker(TrackingConfig(tracking_uri=uri, artifact_location=artifacts, model_name=name))


@pytest.fixture
def model_folder(tmp_path):
    """A stand-in model folder (the registry only moves it around; loading is tested elsewhere)."""
    folder = tmp_path / "model"
    folder.mkdir()
    (folder / "config.json").write_text('{"layout": "per_robot"}')
    (folder / "weights.safetensors").write_bytes(b"\x00" * 16)
    return folder
