"""The baseline names, how to parse a ``--baselines`` list, and how to build each one.

Analytical baselines (``unicycle``, ``constant_velocity``) need nothing; the calibrated unicycles
(``calibrated_unicycle``, ``calibrated_unicycle_per_robot``) need the opened dataset, whose train
split their odometry calibration is fitted on (stored as ``calibration.json`` beside it); learned
ones (``gru``, ``lstm``, ``tcn``, ``transformer``) are built from a
:class:`~pincode.baselines.spec.NetSpec`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from pincode.baselines.constant_velocity import ConstantVelocityForecaster
from pincode.baselines.spec import NetSpec
from pincode.baselines.unicycle import UnicycleForecaster
from pincode.errors import ConfigError

if TYPE_CHECKING:
    from pincode.baselines.residual import ResidualForecaster
    from pincode.data.loader import Dataset

ANALYTIC = ("unicycle", "calibrated_unicycle", "calibrated_unicycle_per_robot", "constant_velocity")
CALIBRATED = ("calibrated_unicycle", "calibrated_unicycle_per_robot")
"""The analytical baselines that need the dataset (their calibration is fitted on its train split)."""
LEARNED = ("gru", "lstm", "tcn", "transformer")
BASELINES = ANALYTIC + LEARNED
ALIASES = {
    "cv": "constant_velocity",
    "uni": "unicycle",
    "cal": "calibrated_unicycle",
    "cal_robot": "calibrated_unicycle_per_robot",
}


def parse_baselines(text: str) -> tuple[str, ...]:
    """``"all"``, ``"none"`` or a comma list (aliases ``cv``, ``uni``, ``cal``, ``cal_robot``) -> canonical
    names, in registry order."""
    text = text.strip()
    if text in ("all", ""):
        return BASELINES
    if text == "none":
        return ()
    names = []
    for raw in text.split(","):
        name = ALIASES.get(raw.strip(), raw.strip())
        if name not in BASELINES:
            raise ConfigError(
                f"--baselines: unknown baseline {raw.strip()!r}; known: all, none, "
                f"{', '.join(BASELINES)}, {', '.join(ALIASES)}"
            )
        names.append(name)
    return tuple(n for n in BASELINES if n in names)


def analytic_baseline(name: str, dataset: "Dataset | str | Path | None" = None):
    """A ready forecaster (the ``forecast(initial_pose, controls, dt_s)`` contract) for an analytical baseline
    (see ``ANALYTIC``).

    ``dataset`` (an opened :class:`~pincode.data.loader.Dataset` or its folder) is needed by the
    calibrated unicycles: their calibration is read from (or fitted on and stored in) it, and the
    per-robot one reads every window's robot ids from its ``index.parquet``.

    Raises:
        ConfigError: an unknown name, or a calibrated baseline without ``dataset``.
    """
    if name == "unicycle":
        return UnicycleForecaster()
    if name == "constant_velocity":
        return ConstantVelocityForecaster()
    if name in CALIBRATED:
        if dataset is None:
            raise ConfigError(
                f"baseline {name!r} needs the dataset (its odometry calibration is fitted on the "
                "train split): call analytic_baseline(name, dataset=open_dataset(path))"
            )
        from pincode.baselines.calibrated_unicycle import CalibratedUnicycleForecaster
        from pincode.data.loader import Dataset, open_dataset

        ds = dataset if isinstance(dataset, Dataset) else open_dataset(dataset)
        return CalibratedUnicycleForecaster.for_dataset(ds, per_robot=name == "calibrated_unicycle_per_robot")
    raise ConfigError(f"{name!r} is not an analytical baseline; those are {', '.join(ANALYTIC)}")


def build_learned(spec: NetSpec) -> ResidualForecaster:
    """A freshly initialised learned baseline (a ``ResidualForecaster``) for ``spec``."""
    if spec.name in ("gru", "lstm"):
        from pincode.baselines.recurrent import RecurrentForecaster

        return RecurrentForecaster(spec)
    if spec.name == "tcn":
        from pincode.baselines.tcn import TCNForecaster

        return TCNForecaster(spec)
    if spec.name == "transformer":
        from pincode.baselines.transformer import TransformerForecaster

        return TransformerForecaster(spec)
    raise ConfigError(f"{spec.name!r} is not a learned baseline; those are {', '.join(LEARNED)}")
