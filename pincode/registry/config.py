"""``TrackingConfig``: where MLflow runs and registered versions go (profile table ``[tracking]``).

A light module (no mlflow), so that :mod:`pincode.settings` can hold one without loading MLflow;
:class:`pincode.registry.tracking.Tracker` is the client built from it.
"""

from __future__ import annotations

from dataclasses import dataclass

from pincode.core.config import require


@dataclass(frozen=True)
class TrackingConfig:
    """Where runs and versions go (profile table ``[tracking]``; the URI usually from the environment)."""

    tracking_uri: str = ""
    """MLflow tracking URI (``http://127.0.0.1:5000``, ``sqlite:///…/mlflow.db``); empty: ``$MLFLOW_TRACKING_URI``."""

    experiment: str = "pincode"
    """Experiment that holds every training run."""

    model_name: str = "pincode-forecaster"
    """Registered model name (docs/operations.md)."""

    artifact_location: str = ""
    """Artifact root for a newly created experiment (empty: the server's default)."""

    def __post_init__(self) -> None:
        require(bool(self.experiment.strip()), "tracking.experiment must not be empty")
        require(bool(self.model_name.strip()), "tracking.model_name must not be empty")
