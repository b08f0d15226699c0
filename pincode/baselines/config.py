"""``BaselineConfig``: how the learned baselines are built (the ``[evaluate.baselines]`` profile table)."""

from __future__ import annotations

from dataclasses import dataclass

from pincode.baselines.spec import LAYOUTS, RESIDUALS
from pincode.core.config import require, require_at_least


@dataclass(frozen=True)
class BaselineConfig:
    """Architecture choices shared by the learned baselines; widths are sized to ``target_params``."""

    target_params: int = 0
    """Parameter count every learned baseline is matched to (the CDE's active parameters); 0 takes
    it from the PINCoDE model config when one is given, else uses ``width``."""
    width: int = 64
    """Hidden width used when no parameter target is known."""
    param_tolerance: float = 0.05
    """Largest accepted relative mismatch between a baseline's parameters and the target."""
    layers: int = 2
    """GRU/LSTM layers, TCN levels, transformer encoder and decoder layers."""
    tcn_layers: int = 5
    """TCN levels (dilations 1 .. 2**(tcn_layers-1)); 5 levels of kernel 3 see 125 steps."""
    kernel_size: int = 3
    """TCN kernel size."""
    heads: int = 4
    """Transformer attention heads."""
    layout: str = "per_robot"
    """``per_robot`` (one robot per sequence, shared weights) or ``joint`` (robots in the channels)."""
    residual: str = "increments"
    """``increments`` (body-frame pose increments, as in the paper) or ``unicycle`` (corrections on top
    of the unicycle integration)."""

    def __post_init__(self) -> None:
        require_at_least(self, 0, "target_params")
        require_at_least(self, 1, "width", "layers", "tcn_layers", "heads")
        require_at_least(self, 2, "kernel_size")
        require(0 < self.param_tolerance < 1, f"param_tolerance must be in (0, 1), got {self.param_tolerance}")
        require(self.layout in LAYOUTS, f"layout must be one of {LAYOUTS}, got {self.layout!r}")
        require(self.residual in RESIDUALS, f"residual must be one of {RESIDUALS}, got {self.residual!r}")
