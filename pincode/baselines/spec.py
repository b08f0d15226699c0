"""The architecture of one learned baseline: everything needed to rebuild it (saved in its artifact).

A :class:`NetSpec` is plain data (JSON-able), so an artifact's ``config.json`` holds it whole and
loading needs nothing else. The normalisation scales come from the training dataset's stats.
"""

from __future__ import annotations

from dataclasses import dataclass

from pincode.config import require
from pincode.core.stats import NormStats

LAYOUTS = ("per_robot", "joint")
RESIDUALS = ("increments", "unicycle")


@dataclass(frozen=True)
class NetSpec:
    """One learned baseline's architecture.

    The network reads, per robot, the initial state ``[(x0 - x_mean)/pos_std, (y0 - y_mean)/pos_std,
    cos theta0, sin theta0]`` in the site's frame (position rotated by ``-scales.phi`` about the mean,
    ``theta0 - scales.phi``: :mod:`pincode.core.frame`) and, per step ``k -> k+1``, the controls
    ``[v_k, omega_k, v_{k+1}, omega_{k+1}]`` (scaled by their stds), and emits a per-step residual ``(dx, dy, dtheta)``.
    """

    name: str
    """Baseline name: ``gru``, ``lstm``, ``tcn`` or ``transformer``."""
    width: int
    """Hidden width (GRU/LSTM hidden size, TCN channels, transformer ``d_model``)."""
    layers: int = 2
    """Recurrent layers, TCN levels, or transformer encoder and decoder layers (each)."""
    layout: str = "per_robot"
    """``per_robot``: one robot per sequence, weights shared (any robot count); ``joint``: the robots
    concatenated into the channels of one sequence (the paper's joint state; needs ``robots``)."""
    residual: str = "increments"
    """``increments``: residuals are pose increments in the body frame, accumulated from the initial
    pose; ``unicycle``: residuals are corrections accumulated on top of the unicycle integration."""
    robots: int = 0
    """Robots per window for the ``joint`` layout (0 for ``per_robot``)."""
    kernel_size: int = 3
    """TCN convolution kernel size (dilations 1, 2, 4, ... per level)."""
    heads: int = 4
    """Transformer attention heads (``width`` must be a multiple)."""
    ff_width: int = 0
    """Transformer feed-forward hidden width; 0 means ``2 * width`` (tuned to match parameter counts)."""
    scales: NormStats = NormStats()
    """Input and output scales (train-split stats)."""

    def __post_init__(self) -> None:
        require(
            self.name in ("gru", "lstm", "tcn", "transformer"),
            f"name must be gru, lstm, tcn or transformer, got {self.name!r}",
        )
        require(self.width >= 1, f"width must be >= 1, got {self.width}")
        require(self.layers >= 1, f"layers must be >= 1, got {self.layers}")
        require(self.layout in LAYOUTS, f"layout must be one of {LAYOUTS}, got {self.layout!r}")
        require(self.residual in RESIDUALS, f"residual must be one of {RESIDUALS}, got {self.residual!r}")
        require(self.layout != "joint" or self.robots >= 1, "robots must be >= 1 for the joint layout")
        require(self.kernel_size >= 2, f"kernel_size must be >= 2, got {self.kernel_size}")
        require(self.heads >= 1, f"heads must be >= 1, got {self.heads}")
        require(self.ff_width >= 0, f"ff_width must be >= 0, got {self.ff_width}")
        require(
            self.name != "transformer" or self.width % self.heads == 0,
            f"width ({self.width}) must be a multiple of heads ({self.heads}) for the transformer",
        )

    @property
    def group(self) -> int:
        """Robots per sequence: ``robots`` for ``joint``, 1 for ``per_robot``."""
        return self.robots if self.layout == "joint" else 1

    @property
    def init_features(self) -> int:
        """Channels of the initial-state vector (4 per robot in the sequence)."""
        return 4 * self.group

    @property
    def step_features(self) -> int:
        """Channels of one step's control features (4 per robot in the sequence)."""
        return 4 * self.group

    @property
    def out_features(self) -> int:
        """Channels of one step's residual (3 per robot in the sequence)."""
        return 3 * self.group

    def to_dict(self) -> dict:
        """Plain data for ``config.json``."""
        from dataclasses import asdict

        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "NetSpec":
        """Inverse of :meth:`to_dict`."""
        data = dict(data)
        data["scales"] = NormStats(**data.get("scales", {}))
        return cls(**data)
