"""The baseline names, how to parse a ``--baselines`` list, and how to build each one.

Analytical baselines (``unicycle``, ``constant_velocity``, ``stationary``) need nothing; the calibrated unicycles
(``calibrated_unicycle``, ``calibrated_unicycle_per_robot``) need the opened dataset, whose train
split their odometry calibration is fitted on (stored as ``calibration.json`` beside it); the
diagnostic ``unicycle_true_controls`` (simulated lakes only, never part of ``all``) needs the dataset
and the ``[simulate]`` config that wrote the lake; learned ones (``gru``, ``lstm``, ``tcn``,
``transformer`` and their ``*_full`` twins on PINCoDE's inputs) are built from a
:class:`~pincode.baselines.spec.NetSpec`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from pincode.baselines.constant_velocity import ConstantVelocityForecaster
from pincode.baselines.spec import NetSpec
from pincode.baselines.stationary import StationaryForecaster
from pincode.baselines.unicycle import UnicycleForecaster
from pincode.core.errors import ConfigError

if TYPE_CHECKING:
    from pincode.baselines.residual import ResidualForecaster
    from pincode.data.loader import Dataset
    from pincode.sim.config import SimConfig

ANALYTIC = ("unicycle", "calibrated_unicycle", "calibrated_unicycle_per_robot", "constant_velocity", "stationary")
CALIBRATED = ("calibrated_unicycle", "calibrated_unicycle_per_robot")
"""The analytical baselines that need the dataset (their calibration is fitted on its train split)."""
LEARNED = ("gru", "lstm", "tcn", "transformer", "gru_full", "lstm_full", "tcn_full", "transformer_full")
"""The learned baselines: each network on the controls and initial state alone, then (``*_full``) on
PINCoDE's inputs as well (its history encoder and online calibration, the site-heading features;
:mod:`pincode.baselines.inputs`)."""
BASELINES = ANALYTIC + LEARNED
"""What ``all`` means: every baseline that any lake supports."""
DIAGNOSTIC = ("unicycle_true_controls",)
"""Evaluation-only rows that read the simulator's truth (asked for by name, never part of ``all``)."""
ALIASES = {
    "true": "unicycle_true_controls",
    "cv": "constant_velocity",
    "uni": "unicycle",
    "cal": "calibrated_unicycle",
    "cal_robot": "calibrated_unicycle_per_robot",
    "stay": "stationary",
}


def parse_baselines(text: str) -> tuple[str, ...]:
    """``"all"``, ``"none"`` or a comma list (``all`` may be one item: ``all,true``; aliases ``cv``, ``uni``,
    ``cal``, ``cal_robot``, ``true``) -> canonical names, in registry order, diagnostics last."""
    text = text.strip()
    if text in ("all", ""):
        return BASELINES
    if text == "none":
        return ()
    known = BASELINES + DIAGNOSTIC
    names: list[str] = []
    for raw in text.split(","):
        name = ALIASES.get(raw.strip(), raw.strip())
        if name == "all":
            names.extend(BASELINES)
            continue
        if name not in known:
            raise ConfigError(
                f"--baselines: unknown baseline {raw.strip()!r}; known: all, none, "
                f"{', '.join(known)}, {', '.join(ALIASES)}"
            )
        names.append(name)
    return tuple(n for n in known if n in names)


def analytic_baseline(name: str, dataset: "Dataset | str | Path | None" = None, sim_config: "SimConfig | None" = None):
    """A ready forecaster (the ``forecast(initial_pose, controls, dt_s)`` contract) for an analytical baseline
    (see ``ANALYTIC``) or a diagnostic (``DIAGNOSTIC``).

    ``dataset`` (an opened :class:`~pincode.data.loader.Dataset` or its folder) is needed by the
    calibrated unicycles: their calibration is read from (or fitted on and stored in) it, and the
    per-robot one reads every window's robot ids from its ``index.parquet``. ``unicycle_true_controls``
    needs it too, and ``sim_config``: the ``[simulate]`` config that wrote the dataset's lake.

    Raises:
        ConfigError: an unknown name, or a baseline without the dataset or config it needs.
    """
    if name == "unicycle":
        return UnicycleForecaster()
    if name == "constant_velocity":
        return ConstantVelocityForecaster()
    if name == "stationary":
        return StationaryForecaster()
    if name in CALIBRATED:
        if dataset is None:
            raise ConfigError(
                f"baseline {name!r} needs the dataset (its odometry calibration is fitted on the "
                "train split): call analytic_baseline(name, dataset=open_dataset(path))"
            )
        from pincode.baselines.calibrated_unicycle import CalibratedUnicycleForecaster

        return CalibratedUnicycleForecaster.for_dataset(
            _opened(dataset), per_robot=name == "calibrated_unicycle_per_robot"
        )
    if name in DIAGNOSTIC:
        if dataset is None or sim_config is None:
            raise ConfigError(
                f"{name!r} needs the dataset and the [simulate] config that wrote its lake: "
                "analytic_baseline(name, dataset=..., sim_config=SimConfig(...))"
            )
        from pincode.baselines.true_controls import TrueControlsUnicycle

        return TrueControlsUnicycle.for_dataset(_opened(dataset), sim_config)
    raise ConfigError(f"{name!r} is not an analytical baseline; those are {', '.join(ANALYTIC + DIAGNOSTIC)}")


def _opened(dataset: "Dataset | str | Path") -> "Dataset":
    """``dataset`` as an opened :class:`~pincode.data.loader.Dataset` (a folder is opened)."""
    from pincode.data.loader import Dataset, open_dataset

    return dataset if isinstance(dataset, Dataset) else open_dataset(dataset)


def build_learned(spec: NetSpec) -> ResidualForecaster:
    """A freshly initialised learned baseline (a ``ResidualForecaster``) for ``spec``."""
    if spec.arch in ("gru", "lstm"):
        from pincode.baselines.recurrent import RecurrentForecaster

        return RecurrentForecaster(spec)
    if spec.arch == "tcn":
        from pincode.baselines.tcn import TCNForecaster

        return TCNForecaster(spec)
    if spec.arch == "transformer":
        from pincode.baselines.transformer import TransformerForecaster

        return TransformerForecaster(spec)
    raise ConfigError(f"{spec.name!r} is not a learned baseline; those are {', '.join(LEARNED)}")
