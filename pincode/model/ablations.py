"""The ablations of paper Table II, each built from the model it ablates (one switch changed).

:func:`ablate` returns the ``ModelConfig`` of an ablation: the same widths, latent and schedule as
``base``, with only what the ablation names switched off:

- ``no_physics`` (``pincode_no_physics``): ``W_uni = W_acc = 0`` and no unicycle prior, so nothing
  of the unicycle is left (the paper's "without physics");
- ``no_prior`` (``pincode_no_prior``): the physics losses kept, the unicycle prior removed; only
  meaningful when ``base`` uses a prior;
- ``no_controls`` (``node_no_controls``): no control path (a neural ODE driven by time alone),
  the losses and prior switches of ``base`` kept (the prior and the field's view of the current
  controls need controls, so they fall away).
"""

from __future__ import annotations

import dataclasses

from pincode.errors import ConfigError
from pincode.model.config import ABLATIONS, ModelConfig


def uses_prior(config: ModelConfig) -> bool:
    """Whether ``config``'s vector field includes a unicycle prior (per_robot or joint)."""
    return config.uses_unicycle_prior or config.uses_joint_unicycle_prior


def applicable_ablations(base: ModelConfig) -> tuple[str, ...]:
    """The ablations that change ``base``: ``no_prior`` only when ``base`` has a prior."""
    return tuple(a for a in ABLATIONS if a != "no_prior" or uses_prior(base))


def ablate(base: ModelConfig, ablation: str) -> ModelConfig:
    """The config of ``ablation`` of ``base`` (see the module docstring).

    Raises:
        ConfigError: an unknown ablation, ``base`` already an ablation, or ``no_prior`` of a model
            without a prior.
    """
    if ablation not in ABLATIONS:
        raise ConfigError(f"unknown ablation {ablation!r}; known: {', '.join(ABLATIONS)}")
    if base.ablation:
        raise ConfigError(f"the model to ablate is itself the ablation {base.ablation!r}")
    if ablation == "no_physics":
        return dataclasses.replace(
            base, w_uni=0.0, w_acc=0.0, ablation=ablation, unicycle_prior=False, joint_unicycle_prior=False
        )
    if ablation == "no_prior":
        if not uses_prior(base):
            raise ConfigError("ablation no_prior: the model has no unicycle prior to remove")
        return dataclasses.replace(base, ablation=ablation, unicycle_prior=False, joint_unicycle_prior=False)
    return dataclasses.replace(base, controls=False, field_inputs="latent", ablation=ablation)
