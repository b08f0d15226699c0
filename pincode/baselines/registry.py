"""The baseline names, how to parse a ``--baselines`` list, and how to build each one.

Analytical baselines (``unicycle``, ``constant_velocity``) need nothing; learned ones (``gru``,
``lstm``, ``tcn``, ``transformer``) are built from a :class:`~pincode.baselines.spec.NetSpec`.
"""

from __future__ import annotations

from torch import nn

from pincode.baselines.constant_velocity import ConstantVelocityForecaster
from pincode.baselines.spec import NetSpec
from pincode.baselines.unicycle import UnicycleForecaster
from pincode.errors import ConfigError

ANALYTIC = ("unicycle", "constant_velocity")
LEARNED = ("gru", "lstm", "tcn", "transformer")
BASELINES = ANALYTIC + LEARNED
ALIASES = {"cv": "constant_velocity", "uni": "unicycle"}


def parse_baselines(text: str) -> tuple[str, ...]:
    """``"all"``, ``"none"`` or a comma list (aliases ``cv``, ``uni``) -> canonical names, in registry order."""
    text = text.strip()
    if text in ("all", ""):
        return BASELINES
    if text == "none":
        return ()
    names = []
    for raw in text.split(","):
        name = ALIASES.get(raw.strip(), raw.strip())
        if name not in BASELINES:
            raise ConfigError(f"--baselines: unknown baseline {raw.strip()!r}; known: all, none, {', '.join(BASELINES)}, cv")
        names.append(name)
    return tuple(n for n in BASELINES if n in names)


def analytic_baseline(name: str):
    """A ready ``Forecaster`` for ``unicycle`` or ``constant_velocity``."""
    if name == "unicycle":
        return UnicycleForecaster()
    if name == "constant_velocity":
        return ConstantVelocityForecaster()
    raise ConfigError(f"{name!r} is not an analytical baseline; those are {', '.join(ANALYTIC)}")


def build_learned(spec: NetSpec) -> nn.Module:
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
