"""``EvalConfig``: the ``[evaluate]`` profile table (horizons, batching, thresholds, report, baselines)."""

from __future__ import annotations

from dataclasses import dataclass, field

from pincode.baselines.config import BaselineConfig
from pincode.config import require


@dataclass(frozen=True)
class EvalConfig:
    """How models are evaluated and reported."""

    horizons_s: tuple[int, ...] = (5, 10, 60)
    """Horizons always scored [s] (the paper's Table I); refused when longer than the dataset's windows."""
    curriculum_horizons_s: tuple[int, ...] = (120, 180, 240)
    """Longer horizons for curriculum models [s]; scored for every model when the windows are long enough."""
    split: str = "val"
    """Dataset split evaluated."""
    batch_size: int = 256
    """Windows per evaluation batch."""
    max_windows: int = 0
    """Evaluate at most this many windows (the first ones, in index order); 0 means all."""
    stride: int = 1
    """Evaluate every ``stride``-th window of the split (windows overlap: 240 s windows slide by 10 s);
    1 evaluates all. Applied before ``max_windows``."""
    moving_threshold_m: float = 0.5
    """A robot is moving in a window when its true position gets farther than this from its start
    within the horizon [m] (displacement, not path length: localisation noise inflates the latter)."""
    baselines: str = "all"
    """Baselines evaluated beside the model: ``all``, ``none`` or a comma list."""
    examples: int = 3
    """Validation windows drawn in the trajectory figure: the most-moving window of each batch, the k most moving of those."""
    histogram_horizon_s: int = 60
    """Horizon of the per-trajectory error histogram [s] (the longest scored one if not scored)."""
    device: str = "cpu"
    """Torch device for the forecasts."""
    threads: int = 1
    """torch intra-op threads of ``pincode evaluate`` (1 is fastest on a shared 2-core CPU; 0 keeps torch's default)."""
    learned: BaselineConfig = field(default_factory=BaselineConfig)
    """How the learned baselines are built and sized (table ``[evaluate.learned]``)."""

    def __post_init__(self) -> None:
        require(len(self.horizons_s) > 0 and all(h >= 1 for h in self.horizons_s),
                f"horizons_s must be positive seconds, got {self.horizons_s}")
        require(all(h >= 1 for h in self.curriculum_horizons_s),
                f"curriculum_horizons_s must be positive seconds, got {self.curriculum_horizons_s}")
        require(self.split in ("train", "val"), f"split must be train or val, got {self.split!r}")
        require(self.batch_size >= 1, f"batch_size must be >= 1, got {self.batch_size}")
        require(self.stride >= 1, f"stride must be >= 1, got {self.stride}")
        require(self.max_windows >= 0, f"max_windows must be >= 0, got {self.max_windows}")
        require(self.moving_threshold_m >= 0, f"moving_threshold_m must be >= 0, got {self.moving_threshold_m}")
        require(self.examples >= 0, f"examples must be >= 0, got {self.examples}")
        require(self.threads >= 0, f"threads must be >= 0, got {self.threads}")
        require(self.histogram_horizon_s >= 1, f"histogram_horizon_s must be >= 1, got {self.histogram_horizon_s}")
