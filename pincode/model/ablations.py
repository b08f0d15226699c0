"""The ablations of paper Table II and one per input, each built from the model it ablates.

:func:`ablate` returns the ``ModelConfig`` of an ablation: the same widths, latent and schedule as
``base``, with only what the ablation names switched off:

- ``no_physics`` (``pincode_no_physics``): ``W_uni = W_acc = 0`` and no unicycle prior, so nothing
  of the unicycle is left (the paper's "without physics");
- ``no_prior`` (``pincode_no_prior``): the physics losses kept, the unicycle prior removed; only
  meaningful when ``base`` uses a prior;
- ``no_controls`` (``node_no_controls``): no control path (a neural ODE driven by time alone),
  the losses and prior switches of ``base`` kept (the prior and the field's view of the current
  controls need controls, so they fall away);
- ``no_controls_no_physics`` (``node_no_controls_no_physics``): both of the above, the paper's row
  without goal controls and without physics;
- ``no_history`` (``pincode_no_history``): no history encoder (``history_s = 0``, so neither its
  context, its online calibration nor its learnt correction); only when ``base`` reads history;
- ``no_calibration`` (``pincode_no_calibration``): the history encoder kept (context and learnt
  correction) without the online odometry calibration; only when ``base`` calibrates;
- ``no_heading`` (``pincode_no_heading``): the vector field without the site-heading features
  (``cos, sin`` of ``theta - phi`` and ``4 (theta - phi)``), the current controls kept; only when
  ``base``'s field reads them (``field_inputs = latent_controls``);
- ``no_reader`` (``pincode_no_reader``): the controls go to the control path as given (after the history
  encoder's correction), without the reference reader; only when ``base`` has one (``reference_reader > 0``).
"""

from __future__ import annotations

import dataclasses

from pincode.core.errors import ConfigError
from pincode.model.config import ABLATIONS, ModelConfig


def inputs_of(config: ModelConfig) -> dict[str, bool | int]:
    """What a PINCoDE model of ``config`` sees and is trained with (the evaluation JSON's ``info.inputs``,
    Table II's columns): ``controls``, ``physics`` (losses), ``prior`` (unicycle), ``history_s`` (0: no
    encoder), ``calibration`` (online fit), ``calibrates_controls`` (that fit applied to the controls, not
    only read as context), ``correction`` (learnt), ``heading`` (site-heading features), ``reader`` (the
    reference reader's width, 0: none), ``idle`` (the idle channel), ``plan_context`` (each robot's plan
    context), ``site_position`` (its start in the site's frame), ``after_plan_head`` (the after-plan head's
    width, 0: none)."""
    return {
        "controls": config.controls,
        "physics": config.physics,
        "prior": uses_prior(config),
        "history_s": config.history_s if config.uses_history else 0,
        "calibration": config.uses_history and config.history_calibration,
        "calibrates_controls": config.uses_history and config.history_calibration and config.calibrate_controls,
        "correction": config.uses_history and config.history_correction,
        "heading": config.uses_heading_features,
        "reader": config.reference_reader if config.uses_reference_reader else 0,
        "idle": config.uses_idle_channel,
        "plan_context": config.uses_plan_context,
        "site_position": config.uses_site_position,
        "after_plan_head": config.after_plan_head if config.uses_after_plan_head else 0,
    }


def uses_prior(config: ModelConfig) -> bool:
    """Whether ``config``'s vector field includes a unicycle prior (per_robot or joint)."""
    return config.uses_unicycle_prior or config.uses_joint_unicycle_prior


def applies(base: ModelConfig, ablation: str) -> bool:
    """Whether ``ablation`` changes ``base`` (an ablation of what ``base`` lacks is not one)."""
    if ablation == "no_prior":
        return uses_prior(base)
    if ablation == "no_history":
        return base.uses_history
    if ablation == "no_calibration":
        return base.uses_history and base.history_calibration
    if ablation == "no_heading":
        return base.uses_heading_features
    if ablation == "no_reader":
        return base.uses_reference_reader
    return True


def applicable_ablations(base: ModelConfig) -> tuple[str, ...]:
    """The ablations that change ``base`` (:func:`applies`), in :data:`~pincode.model.config.ABLATIONS` order."""
    return tuple(a for a in ABLATIONS if applies(base, a))


_LACKS = {
    "no_prior": "the model has no unicycle prior to remove",
    "no_history": "the model has no history encoder to remove (history_s = 0)",
    "no_calibration": "the model has no online calibration to remove (history_s = 0 or history_calibration = false)",
    "no_heading": "the model's field reads no heading features (field_inputs = latent_controls, per_robot)",
    "no_reader": "the model has no reference reader to remove (reference_reader = 0)",
}


def ablate(base: ModelConfig, ablation: str) -> ModelConfig:
    """The config of ``ablation`` of ``base`` (see the module docstring).

    Raises:
        ConfigError: an unknown ablation, ``base`` already an ablation, or an ablation of an input or
            prior ``base`` does not have.
    """
    if ablation not in ABLATIONS:
        raise ConfigError(f"unknown ablation {ablation!r}; known: {', '.join(ABLATIONS)}")
    if base.ablation:
        raise ConfigError(f"the model to ablate is itself the ablation {base.ablation!r}")
    if not applies(base, ablation):
        raise ConfigError(f"ablation {ablation}: {_LACKS[ablation]}")
    without_prior = dataclasses.replace(base, unicycle_prior=False, joint_unicycle_prior=False)
    if ablation == "no_physics":
        return dataclasses.replace(without_prior, w_uni=0.0, w_acc=0.0, ablation=ablation)
    if ablation == "no_prior":
        return dataclasses.replace(without_prior, ablation=ablation)
    if ablation == "no_controls":
        return dataclasses.replace(base, controls=False, field_inputs="latent", ablation=ablation)
    if ablation == "no_controls_no_physics":
        return dataclasses.replace(
            without_prior, controls=False, field_inputs="latent", w_uni=0.0, w_acc=0.0, ablation=ablation
        )
    if ablation == "no_history":
        return dataclasses.replace(
            base, history_s=0, history_correction=False, history_calibration=False, ablation=ablation
        )
    if ablation == "no_calibration":
        return dataclasses.replace(base, history_calibration=False, ablation=ablation)
    if ablation == "no_reader":
        return dataclasses.replace(base, reference_reader=0, ablation=ablation)
    return dataclasses.replace(base, field_heading=False, ablation=ablation)
