"""``EvalConfig``: the ``[evaluate]`` profile table (horizons, batching, thresholds, report, baselines)."""

from __future__ import annotations

from dataclasses import dataclass, field

from pincode.baselines.config import BaselineConfig
from pincode.core.config import require, require_at_least


@dataclass(frozen=True)
class EvalConfig:
    """How models are evaluated and reported."""

    horizons_s: tuple[int, ...] = (5, 10, 60)
    """Horizons always scored [s] (the paper's Table I); refused when longer than the dataset's windows."""
    curriculum_horizons_s: tuple[int, ...] = (120, 180, 240)
    """Longer horizons for curriculum models [s]; scored for every model when the windows are long enough."""
    split: str = "val"
    """Dataset split evaluated: ``test`` for every reported or gated figure (the profiles), ``val`` for
    choices (stage, layout, hyperparameters), ``train`` for diagnostics."""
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
    """Validation windows drawn in the trajectory figure: the most-moving window of each batch, the k most moving of
        those."""
    histogram_horizon_s: int = 60
    """Horizon of the per-trajectory error histogram [s] (the longest scored one if not scored)."""
    device: str = "cpu"
    """Torch device for the forecasts."""
    threads: int = 1
    """torch intra-op threads of ``pincode evaluate`` (1 is fastest on a shared 2-core CPU; 0 keeps torch's default)."""
    interval_draws: int = 1000
    """Bootstrap draws of the 95 % intervals (:mod:`pincode.eval.uncertainty`); 0 turns intervals off."""
    interval_level: float = 0.95
    """Coverage of the intervals."""
    interval_min_days: int = 5
    """Resample whole days when the split has at least this many, else blocks of ``interval_block_s``."""
    interval_block_s: int = 3600
    """Block length [s] of window start times when there are too few days (1 h: 15 disjoint 240 s windows)."""
    controls: str = "logged"
    """Which inputs every model is fed: ``known`` (a live forecast's: the causal start and history and the
    references of the plans known at each window's start; needs a dataset built from a lake with plans)
    or ``logged`` (the paper's protocol: the spline start and the logged future odometry, hindsight only)."""
    learned: BaselineConfig = field(default_factory=BaselineConfig)
    """How the learned baselines are built and sized (table ``[evaluate.learned]``)."""

    def __post_init__(self) -> None:
        require(
            len(self.horizons_s) > 0 and all(h >= 1 for h in self.horizons_s),
            f"horizons_s must be positive seconds, got {self.horizons_s}",
        )
        require(
            all(h >= 1 for h in self.curriculum_horizons_s),
            f"curriculum_horizons_s must be positive seconds, got {self.curriculum_horizons_s}",
        )
        require(self.split in ("train", "val", "test"), f"split must be train, val or test, got {self.split!r}")
        require(self.controls in ("known", "logged"), f"controls must be known or logged, got {self.controls!r}")
        require(
            self.interval_draws == 0 or self.interval_draws >= 100,
            f"interval_draws must be 0 (off) or >= 100, got {self.interval_draws}",
        )
        require(0.5 <= self.interval_level < 1.0, f"interval_level must be in [0.5, 1), got {self.interval_level}")
        require(self.interval_min_days >= 2, f"interval_min_days must be >= 2, got {self.interval_min_days}")
        require(self.interval_block_s >= 60, f"interval_block_s must be >= 60 s, got {self.interval_block_s}")
        require_at_least(self, 1, "batch_size", "stride", "histogram_horizon_s")
        require_at_least(self, 0, "max_windows", "moving_threshold_m", "examples", "threads")
