"""``TrainConfig``: optimisation, schedule, stages and speed settings (profile ``[train]``)."""

from __future__ import annotations

from dataclasses import dataclass

from pincode.config import require

PRECISIONS = ("fp32", "bf16")


@dataclass(frozen=True)
class TrainConfig:
    """How the autoencoder, the CDE and the curriculum stages are trained."""

    lr: float = 3e-4
    """Initial Adam learning rate (paper 3e-4)."""
    lr_min: float = 3e-7
    """Final learning rate of the cosine annealing (paper 3e-7)."""
    batch_size: int = 64
    """Windows per optimisation step (global: split across DDP processes)."""
    epochs: int = 10
    """Epochs of the 60 s CDE stage."""
    max_steps: int = 0
    """Stop the CDE stage after this many steps (0: no cap; the cosine then spans the cap)."""
    clip_norm: float = 1.0
    """Gradient clipping: maximum global L2 norm."""
    seed: int = 0
    """Seed of the weight initialisation and of the shuffling."""
    precision: str = "fp32"
    """``fp32`` or ``bf16`` (autocast of the forward pass; losses in fp32)."""
    eval_every: int = 50
    """Validate and write a checkpoint every this many steps (and at the end)."""
    eval_windows: int = 256
    """Validation windows scored at each evaluation (0: the whole split)."""
    threads: int = 1
    """torch intra-op threads per process (1 is fastest for small models on a shared 2-core CPU)."""
    horizon_s: int = 60
    """Horizon of the CDE stage [s] (paper 60)."""
    curriculum_horizons_s: tuple[int, ...] = (120, 180, 240)
    """Horizons of the curriculum stages, each fine-tuned from the previous one [s]."""
    curriculum_epochs: int = 2
    """Epochs of each curriculum stage."""
    curriculum_max_steps: int = 0
    """Step cap of each curriculum stage (0: none)."""
    curriculum_lr: float = 1e-4
    """Initial learning rate of the curriculum stages (fine-tuning)."""
    ae_lr: float = 1e-3
    """Learning rate of the autoencoder (constant cosine to ``lr_min``)."""
    ae_epochs: int = 20
    """Epoch budget of the autoencoder."""
    ae_max_steps: int = 0
    """Step cap of the autoencoder (0: none)."""
    ae_target_m: float = 0.1
    """Stop the autoencoder once its mean validation reconstruction error is below this [m]."""
    ae_horizon_s: int = 240
    """Window length whose poses the autoencoder learns from [s] (per_robot: the longest curriculum horizon)."""
    ae_batch_size: int = 64
    """Windows per autoencoder step."""
    select_stage: str = "best"
    """Which forecasting stage is the run's model (``pincode.train.selection``): ``best`` (lowest
    validation ADE at ``select_horizon_s``) or ``last`` (the longest curriculum stage, as the paper)."""
    select_horizon_s: int = 0
    """Horizon at which ``best`` compares the stages [s] (set it to the registry gate's horizon;
    0: ``horizon_s``, the CDE stage's, which every stage reports)."""

    def __post_init__(self) -> None:
        require(self.lr > 0, f"lr: must be > 0, got {self.lr}")
        require(0 <= self.lr_min <= self.lr, f"lr_min: must be in [0, lr={self.lr}], got {self.lr_min}")
        require(self.batch_size >= 1, f"batch_size: must be >= 1, got {self.batch_size}")
        require(self.epochs >= 1, f"epochs: must be >= 1, got {self.epochs}")
        require(self.max_steps >= 0, f"max_steps: must be >= 0, got {self.max_steps}")
        require(self.clip_norm > 0, f"clip_norm: must be > 0, got {self.clip_norm}")
        require(self.precision in PRECISIONS, f"precision: {self.precision!r} is not one of {', '.join(PRECISIONS)}")
        require(self.eval_every >= 1, f"eval_every: must be >= 1, got {self.eval_every}")
        require(self.eval_windows >= 0, f"eval_windows: must be >= 0, got {self.eval_windows}")
        require(self.threads >= 1, f"threads: must be >= 1, got {self.threads}")
        require(self.horizon_s >= 2, f"horizon_s: must be >= 2 s, got {self.horizon_s}")
        require(all(h > 0 for h in self.curriculum_horizons_s),
                f"curriculum_horizons_s: must be positive seconds, got {self.curriculum_horizons_s}")
        require(list(self.curriculum_horizons_s) == sorted(set(self.curriculum_horizons_s)),
                f"curriculum_horizons_s: must increase strictly, got {self.curriculum_horizons_s}")
        require(self.curriculum_epochs >= 1, f"curriculum_epochs: must be >= 1, got {self.curriculum_epochs}")
        require(self.curriculum_max_steps >= 0, f"curriculum_max_steps: must be >= 0, got {self.curriculum_max_steps}")
        require(self.curriculum_lr > 0, f"curriculum_lr: must be > 0, got {self.curriculum_lr}")
        require(self.ae_lr > 0, f"ae_lr: must be > 0, got {self.ae_lr}")
        require(self.ae_epochs >= 1, f"ae_epochs: must be >= 1, got {self.ae_epochs}")
        require(self.ae_max_steps >= 0, f"ae_max_steps: must be >= 0, got {self.ae_max_steps}")
        require(self.ae_target_m > 0, f"ae_target_m: must be > 0 m, got {self.ae_target_m}")
        require(self.ae_horizon_s >= 1, f"ae_horizon_s: must be >= 1 s, got {self.ae_horizon_s}")
        require(self.ae_batch_size >= 1, f"ae_batch_size: must be >= 1, got {self.ae_batch_size}")
        require(self.select_stage in ("best", "last"), f"select_stage: {self.select_stage!r} is not one of best, last")
        require(0 <= self.select_horizon_s <= self.horizon_s,
                f"select_horizon_s: must be in [0, horizon_s={self.horizon_s}] s (every stage reports it; 0: horizon_s), "
                f"got {self.select_horizon_s}")

    @property
    def selection_horizon_s(self) -> int:
        """The horizon the stages are compared at [s]: ``select_horizon_s``, or ``horizon_s`` when 0."""
        return self.select_horizon_s or self.horizon_s


@dataclass(frozen=True)
class LoopSettings:
    """What one run of :func:`pincode.train.loop.train_loop` needs (built per stage from a TrainConfig)."""

    lr: float = 3e-4
    """Initial learning rate."""
    lr_min: float = 3e-7
    """Final learning rate of the cosine schedule."""
    epochs: int = 1
    """Epochs over the batch source."""
    max_steps: int = 0
    """Step cap (0: epochs decide)."""
    clip_norm: float = 1.0
    """Maximum global gradient norm."""
    precision: str = "fp32"
    """``fp32`` or ``bf16`` autocast."""
    eval_every: int = 50
    """Evaluate and checkpoint every this many steps (and at the end)."""
    seed: int = 0
    """Seed of the torch RNG at the start."""

    def __post_init__(self) -> None:
        require(self.lr > 0, f"lr: must be > 0, got {self.lr}")
        require(0 <= self.lr_min <= self.lr, f"lr_min: must be in [0, lr], got {self.lr_min}")
        require(self.epochs >= 1, f"epochs: must be >= 1, got {self.epochs}")
        require(self.max_steps >= 0, f"max_steps: must be >= 0, got {self.max_steps}")
        require(self.clip_norm > 0, f"clip_norm: must be > 0, got {self.clip_norm}")
        require(self.precision in PRECISIONS, f"precision: {self.precision!r} is not one of {', '.join(PRECISIONS)}")
        require(self.eval_every >= 1, f"eval_every: must be >= 1, got {self.eval_every}")
