"""The PINCoDE model: pose autoencoder, latent neural CDE (joint and per_robot), losses, artifact.

Public API::

    ModelConfig                                configuration (stats: ``pincode.core.NormStats``)
    PINCoDE                                    the forecaster (``forecast(initial_pose, controls, dt_s)``)
    PoseAutoencoder, VectorField               its parts
    LatentSolver, TorchcdeRK4                  the solver interface and its torchcde backend
    ControlPath                                the CDE's driving path (``control_path`` from its module)
    LossWeights, forecast_losses, prediction_loss, unicycle_loss, unicycle_residual, acceleration_loss
    save_artifact, load_artifact               (import from ``pincode.model.artifact``)

Submodules are imported on first attribute access (no torch import for ``import pincode.model``).
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "ModelConfig": "pincode.model.config",
    "PINCoDE": "pincode.model.pincode_model",
    "PoseAutoencoder": "pincode.model.autoencoder",
    "VectorField": "pincode.model.vector_field",
    "LatentSolver": "pincode.model.solver",
    "TorchcdeRK4": "pincode.model.solver",
    "ControlPath": "pincode.model.control_path",
    "LossWeights": "pincode.model.losses",
    "forecast_losses": "pincode.model.losses",
    "prediction_loss": "pincode.model.losses",
    "unicycle_loss": "pincode.model.losses",
    "unicycle_residual": "pincode.model.losses",
    "acceleration_loss": "pincode.model.losses",
    "save_artifact": "pincode.model.artifact",
    "load_artifact": "pincode.model.artifact",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
