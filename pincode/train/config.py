"""``TrainConfig``: optimisation, schedules, stages and speed settings (profile ``[train]``).

Each stage kind has its own :class:`Schedule` (profile sub-tables ``[train.cde]``,
``[train.curriculum]``, ``[train.autoencoder]``); :class:`LoopSettings`, what one run of the
training loop needs, is a schedule's :class:`Cosine` part plus the fields every stage shares
(:meth:`LoopSettings.from_schedule`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

from pincode.core.config import renamed_keys, require, require_at_least, require_one_of, require_positive

PRECISIONS = ("fp32", "bf16")


def _check_shared(config: Any) -> None:
    """The checks of ``clip_norm``, ``precision``, ``eval_every`` (a :class:`TrainConfig` or :class:`LoopSettings`)."""
    require_positive(config, "clip_norm")
    require_one_of(config, "precision", PRECISIONS)
    require_at_least(config, 1, "eval_every")


@dataclass(frozen=True)
class Cosine:
    """Adam from ``lr`` to ``lr_min`` (cosine annealing) over ``epochs``, capped at ``max_steps``:
    the part that :class:`Schedule` and :class:`LoopSettings` share."""

    lr: float = 3e-4
    """Initial Adam learning rate (paper 3e-4)."""
    lr_min: float = 3e-7
    """Final learning rate of the cosine annealing (at most ``lr``; paper 3e-7)."""
    epochs: int = 1
    """Epochs over the train windows (the batch source)."""
    max_steps: int = 0
    """Stop after this many steps (0: no cap, epochs decide; the cosine spans the steps taken)."""

    def __post_init__(self) -> None:
        require_positive(self, "lr")
        require(0 <= self.lr_min <= self.lr, f"lr_min: must be in [0, lr={self.lr}], got {self.lr_min}")
        require_at_least(self, 1, "epochs")
        require_at_least(self, 0, "max_steps")


@dataclass(frozen=True)
class Schedule(Cosine):
    """One stage kind's schedule (a profile sub-table such as ``[train.cde]``): :class:`Cosine` and a batch size."""

    epochs: int = 10
    """Epochs over the stage's train windows."""
    batch_size: int = 64
    """Windows per optimisation step (global: split across DDP processes)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        require_at_least(self, 1, "batch_size")


@dataclass(frozen=True)
class TrainConfig:
    """How the autoencoder, the CDE and the curriculum stages are trained."""

    cde: Schedule = field(default_factory=Schedule)
    """Schedule of the CDE stage at ``horizon_s`` (paper: Adam 3e-4 -> 3e-7, batch 64; profile
    ``[train.cde]``); its ``batch_size`` also batches the validation windows of every stage."""
    curriculum: Schedule = field(default_factory=lambda: Schedule(lr=1e-4, epochs=2))
    """Schedule of each curriculum stage (fine-tuning; profile ``[train.curriculum]``); ``pincode train
    finetune`` uses its ``lr`` and ``lr_min`` with the CDE stage's budget and batch."""
    known: Schedule = field(default_factory=lambda: Schedule(lr=1e-3, lr_min=3e-6, epochs=1, max_steps=200))
    """Schedule of the known-input fine-tune (stage ``known_<H>``, profile ``[train.known]``): with
    ``inputs = "known"`` the CDE stage trained on the logged odometry (the paper's proxy) is fine-tuned
    at ``horizon_s`` on known-at-t0 inputs, and the curriculum continues from it on known inputs."""
    autoencoder: Schedule = field(default_factory=lambda: Schedule(lr=1e-3, epochs=20))
    """Schedule of the autoencoder (profile ``[train.autoencoder]``): a budget that ``ae_target_m`` may end early."""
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
    keep_freed_memory: bool = True
    """Keep the host memory a step frees in the process for the next step (glibc's malloc thresholds,
    :mod:`pincode.train.host_memory`: 1.2x at 240 s on the demo model); the process keeps its peak
    memory until it exits. No effect off Linux/glibc."""
    horizon_s: int = 60
    """Horizon of the CDE stage [s] (paper 60)."""
    curriculum_horizons_s: tuple[int, ...] = (120, 180, 240)
    """Horizons of the curriculum stages, each fine-tuned from the previous one [s]."""
    ae_target_m: float = 0.1
    """Stop the autoencoder once its mean validation reconstruction error is below this [m]."""
    ae_horizon_s: int = 240
    """Window length whose poses the autoencoder learns from [s] (per_robot: the longest curriculum horizon)."""
    inputs: str = "logged"
    """The inputs the run's model is trained for (``pincode.data.loader.INPUTS``): ``logged`` (the paper's:
    the spline start and the logged future odometry, hindsight only; every stage trains and validates
    on them) or ``known`` (a live forecast's: the causal start and history and the references of the
    plans known at each window's start; needs a dataset built from a lake with plans): the CDE stage
    still pretrains on the logged odometry, stage ``known_<H>`` fine-tunes it on known inputs
    (``[train.known]``; from scratch on known inputs did worse on the demo's validation day), and the
    curriculum and the stage selection use known inputs. The autoencoder reads poses only."""
    calibrate_references: bool = False
    """With ``inputs = "known"`` and a model with ``history_calibration``: whether the known stage (and
    the curriculum that continues from it, and a ``*_full`` baseline's known phase) corrects the plans'
    references by each robot's online odometry calibration, as the CDE stage corrects the logged
    odometry. False (default): the fit still informs the history context, but the references reach the
    learnt correction as planned: they are the intended motion, not an odometry reading, so an
    odometry scale or gyro bias does not apply to them. Chosen on the validation days of both profiles
    (docs/training.md): ADE@60 s 1.113 m against 1.197 (demo), 1.162 against 1.240 (bench)."""
    select_stage: str = "best"
    """Which forecasting stage is the run's model (``pincode.train.selection``): ``best`` (lowest
    validation ADE at ``select_horizon_s``) or ``last`` (the longest curriculum stage, as the paper)."""
    select_horizon_s: int = 0
    """Horizon at which ``best`` compares the stages [s] (set it to the registry gate's horizon;
    0: ``horizon_s``, the CDE stage's, which every stage reports)."""

    RENAMED: ClassVar[dict[str, tuple[str, ...]]] = {
        "lr": ("cde.lr",),
        "lr_min": ("cde.lr_min", "curriculum.lr_min", "autoencoder.lr_min"),
        "batch_size": ("cde.batch_size", "curriculum.batch_size"),
        "epochs": ("cde.epochs",),
        "max_steps": ("cde.max_steps",),
        "curriculum_lr": ("curriculum.lr",),
        "curriculum_epochs": ("curriculum.epochs",),
        "curriculum_max_steps": ("curriculum.max_steps",),
        "ae_lr": ("autoencoder.lr",),
        "ae_epochs": ("autoencoder.epochs",),
        "ae_max_steps": ("autoencoder.max_steps",),
        "ae_batch_size": ("autoencoder.batch_size",),
    }
    """The flat keys of the previous release and where each now lives (accepted with a warning for one
    release): the flat ``lr_min`` was shared by every stage and ``batch_size`` by the CDE and curriculum."""

    def __post_init__(self) -> None:
        for name in ("cde", "curriculum", "autoencoder", "known"):
            require(
                isinstance(getattr(self, name), Schedule), f"{name}: must be a Schedule, got {getattr(self, name)!r}"
            )
        _check_shared(self)
        require_at_least(self, 0, "eval_windows")
        require_at_least(self, 1, "threads")
        require_at_least(self, 2, "horizon_s", unit=" s")
        require(
            all(h > 0 for h in self.curriculum_horizons_s),
            f"curriculum_horizons_s: must be positive seconds, got {self.curriculum_horizons_s}",
        )
        require(
            list(self.curriculum_horizons_s) == sorted(set(self.curriculum_horizons_s)),
            f"curriculum_horizons_s: must increase strictly, got {self.curriculum_horizons_s}",
        )
        require_positive(self, "ae_target_m", unit=" m")
        require_at_least(self, 1, "ae_horizon_s", unit=" s")
        require(self.inputs in ("logged", "known"), f"inputs: {self.inputs!r} is not one of logged, known")
        require(self.select_stage in ("best", "last"), f"select_stage: {self.select_stage!r} is not one of best, last")
        require(
            0 <= self.select_horizon_s <= self.horizon_s,
            f"select_horizon_s: must be in [0, horizon_s={self.horizon_s}] s (every stage reports it; 0: horizon_s), "
            f"got {self.select_horizon_s}",
        )

    @classmethod
    def upgrade_keys(cls, values: dict[str, Any]) -> tuple[dict[str, Any], list[tuple[str, str]]]:
        """A ``[train]`` table with the previous release's flat keys moved into the sub-tables
        (:data:`RENAMED`); the moved ``(old, new)`` pairs (``pincode.core.config.from_mapping`` warns).

        As before, the flat ``lr_min`` is capped at the curriculum's and the autoencoder's ``lr``.
        """
        upgraded, moved = renamed_keys(values, cls.RENAMED, "train")
        for f in fields(cls):
            given = values.get(f.name)
            if f.name in ("curriculum", "autoencoder") and "lr_min" in values and "lr_min" not in (given or {}):
                sub = upgraded[f.name]
                lr = sub.get("lr", f.default_factory().lr)  # type: ignore[operator]
                if all(isinstance(v, (int, float)) for v in (lr, sub["lr_min"])):
                    sub["lr_min"] = min(sub["lr_min"], lr)
        return upgraded, moved

    @property
    def selection_horizon_s(self) -> int:
        """The horizon the stages are compared at [s]: ``select_horizon_s``, or ``horizon_s`` when 0."""
        return self.select_horizon_s or self.horizon_s


@dataclass(frozen=True)
class LoopSettings(Cosine):
    """What one run of :func:`pincode.train.loop.train_loop` needs (per stage: :meth:`from_schedule`):
    :class:`Cosine` and the fields every stage shares."""

    clip_norm: float = 1.0
    """Maximum global gradient norm."""
    precision: str = "fp32"
    """``fp32`` or ``bf16`` autocast."""
    eval_every: int = 50
    """Evaluate and checkpoint every this many steps (and at the end)."""
    seed: int = 0
    """Seed of the torch RNG at the start."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_shared(self)

    @classmethod
    def from_schedule(cls, schedule: Schedule, config: TrainConfig) -> "LoopSettings":
        """A stage's settings: ``schedule``'s rates and budget with ``config``'s clipping, precision,
        evaluation period and seed (the schedule's ``batch_size`` goes to the batch source)."""
        return cls(
            lr=schedule.lr,
            lr_min=schedule.lr_min,
            epochs=schedule.epochs,
            max_steps=schedule.max_steps,
            clip_norm=config.clip_norm,
            precision=config.precision,
            eval_every=config.eval_every,
            seed=config.seed,
        )
