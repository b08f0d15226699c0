"""Baselines behind the models' ``forecast(initial_pose, controls, dt_s)`` contract: analytical
(``unicycle``, ``calibrated_unicycle``, ``calibrated_unicycle_per_robot``, ``constant_velocity``) and learned
discrete-time residual forecasters (``gru``, ``lstm``, ``tcn``, ``transformer``).

Public API (imported lazily by name; no work at import):

- :func:`pincode.baselines.unicycle.integrate_unicycle`, :class:`~pincode.baselines.unicycle.UnicycleForecaster`
- :class:`~pincode.baselines.constant_velocity.ConstantVelocityForecaster`
- :class:`~pincode.baselines.calibrated_unicycle.CalibratedUnicycleForecaster`: the unicycle on controls corrected
  by the dataset's odometry calibration (:mod:`pincode.data.calibration`, fitted on the train days)
- :data:`~pincode.baselines.registry.BASELINES`, :func:`~pincode.baselines.registry.parse_baselines`,
  :func:`~pincode.baselines.registry.analytic_baseline`, :func:`~pincode.baselines.registry.build_learned`
- :class:`~pincode.baselines.spec.NetSpec`, :class:`~pincode.baselines.config.BaselineConfig`
- :func:`~pincode.baselines.sizing.count_parameters`, :func:`~pincode.baselines.sizing.match_width`
- :func:`~pincode.baselines.artifact.save_baseline`, :func:`~pincode.baselines.artifact.load_baseline`
- :func:`~pincode.baselines.train.train_baseline`
"""
