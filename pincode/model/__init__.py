"""PINCoDE: the pose autoencoder, the latent CDE (``joint`` and ``per_robot``), the history encoder, the
losses and the model artifact (docs/model.md).

What users import:

- ``ModelConfig``: profile ``[model]``
- ``PINCoDE``: the forecaster
- ``save_artifact``: a model folder (config and weights)
- ``load_artifact``

Everything else is reachable by its module (``pincode.model.<module>``); the list above is the
package's promise.
"""

from __future__ import annotations

from pincode.core.lazy import lazy_exports

_EXPORTS = {
    "ModelConfig": "pincode.model.config",
    "PINCoDE": "pincode.model.pincode_model",
    "save_artifact": "pincode.model.artifact",
    "load_artifact": "pincode.model.artifact",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
