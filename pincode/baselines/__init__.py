"""Baselines behind the models' ``forecast(initial_pose, controls, dt_s)`` contract: analytical
(``unicycle``, ``calibrated_unicycle``, ``calibrated_unicycle_per_robot``, ``constant_velocity``) and learned
discrete-time residual forecasters (``gru``, ``lstm``, ``tcn``, ``transformer``, and their ``*_full`` twins on
PINCoDE's inputs, which also take ``history=``: :mod:`pincode.baselines.inputs`).

Public API:

- :func:`~pincode.baselines.unicycle.integrate_unicycle`, :class:`~pincode.baselines.unicycle.UnicycleForecaster`
- :class:`~pincode.baselines.constant_velocity.ConstantVelocityForecaster`
- :class:`~pincode.baselines.calibrated_unicycle.CalibratedUnicycleForecaster`: the unicycle on controls corrected
  by the dataset's odometry calibration (:mod:`pincode.data.calibration`, fitted on the train days)
- :class:`~pincode.baselines.true_controls.TrueControlsUnicycle`: diagnostic ``unicycle_true_controls``, the
  unicycle on the simulator's noise-free controls (simulated lakes, evaluation only)
- :data:`~pincode.baselines.registry.BASELINES`, :func:`~pincode.baselines.registry.parse_baselines`,
  :func:`~pincode.baselines.registry.analytic_baseline`, :func:`~pincode.baselines.registry.build_learned`
- :class:`~pincode.baselines.spec.NetSpec`, :class:`~pincode.baselines.config.BaselineConfig`
- :func:`~pincode.baselines.sizing.count_parameters`, :func:`~pincode.baselines.sizing.match_width`
- :func:`~pincode.baselines.artifact.save_baseline`, :func:`~pincode.baselines.artifact.load_baseline`
- :func:`~pincode.baselines.train.train_baseline`

A new baseline: docs/architecture.md, "Where a newcomer adds ...".
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "integrate_unicycle": "pincode.baselines.unicycle",
    "UnicycleForecaster": "pincode.baselines.unicycle",
    "ConstantVelocityForecaster": "pincode.baselines.constant_velocity",
    "CalibratedUnicycleForecaster": "pincode.baselines.calibrated_unicycle",
    "TrueControlsUnicycle": "pincode.baselines.true_controls",
    "BASELINES": "pincode.baselines.registry",
    "DIAGNOSTIC": "pincode.baselines.registry",
    "parse_baselines": "pincode.baselines.registry",
    "analytic_baseline": "pincode.baselines.registry",
    "build_learned": "pincode.baselines.registry",
    "NetSpec": "pincode.baselines.spec",
    "BaselineConfig": "pincode.baselines.config",
    "count_parameters": "pincode.baselines.sizing",
    "match_width": "pincode.baselines.sizing",
    "save_baseline": "pincode.baselines.artifact",
    "load_baseline": "pincode.baselines.artifact",
    "train_baseline": "pincode.baselines.train",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
