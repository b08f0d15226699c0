"""The architecture of one learned baseline: everything needed to rebuild it (saved in its artifact).

A :class:`NetSpec` is plain data (JSON-able), so an artifact's ``config.json`` holds it whole and
loading needs nothing else. The normalisation scales come from the training dataset's stats.

A name ending in ``_full`` (``gru_full``, ...) is the same network on PINCoDE's inputs
(:mod:`pincode.baselines.inputs`): the heading features always, and the history encoder when
``history_s > 0``; a plain name reads neither, so a row's name says what it saw.
"""

from __future__ import annotations

from dataclasses import dataclass

from pincode.core.config import require
from pincode.core.stats import NormStats

LAYOUTS = ("per_robot", "joint")
RESIDUALS = ("increments", "unicycle")
ARCHITECTURES = ("gru", "lstm", "tcn", "transformer")
FULL = "_full"
"""Suffix of a baseline on PINCoDE's inputs (history encoder, online calibration, heading features)."""


def architecture_of(name: str) -> str:
    """``"gru_full" -> "gru"``: the network a baseline name builds."""
    return name.removesuffix(FULL)


@dataclass(frozen=True)
class NetSpec:
    """One learned baseline's architecture.

    The network reads, per robot, the initial state ``[(x0 - x_mean)/pos_std, (y0 - y_mean)/pos_std,
    cos theta0, sin theta0]`` in the site's frame (position rotated by ``-scales.phi`` about the mean,
    ``theta0 - scales.phi``: :mod:`pincode.core.frame`) and, per step ``k -> k+1``, the controls
    ``[v_k, omega_k, v_{k+1}, omega_{k+1}]`` (scaled by their stds), and emits a per-step residual ``(dx, dy, dtheta)``.
    A ``*_full`` spec reads PINCoDE's inputs besides (:mod:`pincode.baselines.inputs`).
    """

    name: str
    """Baseline name: ``gru``, ``lstm``, ``tcn`` or ``transformer``, or one with ``_full`` (PINCoDE's inputs)."""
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
    history_s: int = 0
    """``*_full`` only: seconds of each robot's past its history encoder reads (PINCoDE's ``history_s``;
    0: no encoder, as for a PINCoDE without one)."""
    history_hidden: int = 32
    """Width of the history encoder's MLPs (PINCoDE's ``history_hidden``)."""
    history_features: int = 8
    """Width K of the history context appended to the initial state (PINCoDE's ``history_features``)."""
    history_calibration: bool = False
    """Correct the controls by each robot's odometry calibration fitted online on its history."""
    history_correction: bool = False
    """Also learn a per-robot odometry correction from the history (zero at initialisation)."""
    calibrate_controls: bool = True
    """With ``history_calibration``: apply the online fit to the controls; False: the fit informs the
    context only (PINCoDE's ``calibrate_controls``: the known phase's plan references, ``[train]
    calibrate_references``)."""
    idle: bool = False
    """``*_full`` only: each step also reads whether the controls move again later, at its two samples
    (:func:`~pincode.model.control_path.idle_after_motion` of the controls as given: PINCoDE's ``idle_channel``,
    which a causal network could not compute from the controls it has seen)."""
    plan_context: bool = False
    """``*_full`` only: the initial state also reads each robot's plan context
    (:mod:`pincode.data.plan_context`: PINCoDE's ``plan_context``)."""

    def __post_init__(self) -> None:
        require(
            architecture_of(self.name) in ARCHITECTURES,
            f"name must be gru, lstm, tcn or transformer (optionally with {FULL}), got {self.name!r}",
        )
        require(
            isinstance(self.history_s, int) and 0 <= self.history_s <= 3600,
            f"history_s must be an integer in [0, 3600] seconds, got {self.history_s!r}",
        )
        require(
            self.full or not (self.history_s or self.history_calibration or self.history_correction),
            f"{self.name}: only a {FULL} baseline reads history (name it {self.name}{FULL})",
        )
        require(self.full or not self.idle, f"{self.name}: only a {FULL} baseline reads the idle flag")
        require(self.full or not self.plan_context, f"{self.name}: only a {FULL} baseline reads the plan context")
        require(
            self.history_hidden >= 1 and self.history_features >= 1,
            f"history_hidden, history_features must be >= 1, got {self.history_hidden}, {self.history_features}",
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
            self.arch != "transformer" or self.width % self.heads == 0,
            f"width ({self.width}) must be a multiple of heads ({self.heads}) for the transformer",
        )

    @property
    def arch(self) -> str:
        """The network: ``gru``, ``lstm``, ``tcn`` or ``transformer``."""
        return architecture_of(self.name)

    @property
    def full(self) -> bool:
        """Whether it reads PINCoDE's inputs (a ``*_full`` name)."""
        return self.name.endswith(FULL)

    @property
    def heading(self) -> bool:
        """Whether it reads the site-heading features (every ``*_full`` baseline)."""
        return self.full

    @property
    def uses_history(self) -> bool:
        """Whether it has a history encoder (``*_full`` with ``history_s > 0``)."""
        return self.full and self.history_s > 0

    @property
    def group(self) -> int:
        """Robots per sequence: ``robots`` for ``joint``, 1 for ``per_robot``."""
        return self.robots if self.layout == "joint" else 1

    @property
    def init_features(self) -> int:
        """Channels of the initial-state vector per robot in the sequence: 4, plus 2 with the heading
        (``cos, sin 4 theta0``), K with the history context and ``PLAN_CONTEXT_FEATURES`` with the plan context."""
        from pincode.data.plan_context import PLAN_CONTEXT_FEATURES  # numpy, torch: not at settings import

        extra = (
            (2 if self.heading else 0)
            + (self.history_features if self.uses_history else 0)
            + (PLAN_CONTEXT_FEATURES if self.plan_context else 0)
        )
        return (4 + extra) * self.group

    @property
    def step_features(self) -> int:
        """Channels of one step's features per robot in the sequence: 4 controls, plus 4 with the heading and
        2 with the idle flag."""
        return (4 + (4 if self.heading else 0) + (2 if self.idle else 0)) * self.group

    @property
    def out_features(self) -> int:
        """Channels of one step's residual (3 per robot in the sequence)."""
        return 3 * self.group

    def inputs(self) -> dict[str, bool | int]:
        """What it sees, as :func:`pincode.model.ablations.inputs_of` says of PINCoDE (the evaluation JSON's
        ``info.inputs``): the controls always; no physics losses' switch of its own (it is trained with
        PINCoDE's) and no prior; the history, calibration, correction, heading and idle flag of a ``*_full`` spec."""
        history = self.uses_history
        return {
            "controls": True,
            "history_s": self.history_s if history else 0,
            "calibration": history and self.history_calibration,
            "calibrates_controls": history and self.history_calibration and self.calibrate_controls,
            "correction": history and self.history_correction,
            "heading": self.heading,
            "idle": self.idle,
            "plan_context": self.plan_context,
        }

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
