"""``ModelConfig``: the PINCoDE architecture, both layouts and the ablation switches (profile ``[model]``).

One config key, ``layout``, selects between the paper's ``joint`` model (one autoencoder and one
latent CDE over the whole fleet of ``n_robots``) and ``per_robot`` (the same encoder / CDE / decoder
applied to every robot with shared weights, any number of robots). The ablations of DESIGN §6 are
switches here too, named by ``ablation`` (:mod:`pincode.model.ablations` builds each from the model
it ablates): ``no_controls`` is ``node_no_controls`` (a neural ODE on the latent, time as the only
path channel), ``no_physics`` is ``pincode_no_physics`` (``w_uni = w_acc = 0`` and no unicycle
prior: the paper's "without physics"), ``no_prior`` is ``pincode_no_prior`` (the physics losses,
no prior), ``no_controls_no_physics`` is ``node_no_controls_no_physics`` (the paper's row without
either); one per input: ``no_history`` (``pincode_no_history``: no history encoder),
``no_calibration`` (``pincode_no_calibration``: the encoder without the online calibration) and
``no_heading`` (``pincode_no_heading``: the field without the site-heading features) and ``no_reader``
(``pincode_no_reader``: the controls go to the control path without the reference reader).
"""

from __future__ import annotations

from dataclasses import dataclass

from pincode.core.config import require, require_at_least, require_one_of, require_positive

LAYOUTS = ("joint", "per_robot")
FIELD_INPUTS = ("latent", "latent_controls")
PRED_LOSSES = ("mse", "distance", "relative", "position")
PHYSICS_RULES = ("euler", "trapezoid")
ABLATIONS = {
    "no_physics": "pincode_no_physics",
    "no_prior": "pincode_no_prior",
    "no_controls": "node_no_controls",
    "no_controls_no_physics": "node_no_controls_no_physics",
    "no_history": "pincode_no_history",
    "no_calibration": "pincode_no_calibration",
    "no_heading": "pincode_no_heading",
    "no_reader": "pincode_no_reader",
}
"""Ablation switch -> the evaluation name of the model it gives (DESIGN §6; issue 28 for the inputs' ones)."""


SOLVERS = ("torchcde", "fixed_rk4")


@dataclass(frozen=True)
class ModelConfig:
    """Architecture and loss weights of a PINCoDE model."""

    layout: str = "per_robot"
    """``"joint"`` (the paper: latent over the fleet's joint pose) or ``"per_robot"`` (shared weights)."""
    n_robots: int = 10
    """Robots per window N; fixes the joint layout's widths (the per_robot layout accepts any N)."""
    latent_per_robot: int = 3
    """Latent size per robot: the joint latent is ``latent_per_robot * n_robots`` (3N = 30 in the paper);
    the per_robot latent is ``latent_per_robot`` for each robot."""
    ae_hidden: int = 512
    """Width of the hidden layers of the encoder and of the decoder."""
    ae_layers: int = 5
    """Linear layers in each of the encoder and decoder MLPs (5 in the paper)."""
    ae_skip: bool = False
    """Add a linear shortcut to the encoder and to the decoder (``MLP(x) + A x``), initialised to the
    identity on the leading dimensions with the MLP's last layer zeroed: with a latent as large as the
    pose features (``latent_per_robot = 4``) the autoencoder starts as an exact pass-through."""
    field_hidden: int = 512
    """Width of the vector field's hidden layers."""
    field_hidden_layers: int = 4
    """Hidden layers of the vector field MLP (4 in the paper)."""
    step_s: float = 1.0
    """Fixed RK4 step of the latent CDE solver [s]."""
    solver: str = "torchcde"
    """The CDE backend, same numbers either way (float rounding): ``"torchcde"`` (torchcde's ``cdeint``,
    :class:`~pincode.model.solver.TorchcdeRK4`) or ``"fixed_rk4"`` (:class:`~pincode.model.fixed_rk4.FixedRK4`:
    the control derivatives of every step evaluated in one call; needs ``step_s`` to divide the 1 s spacing)."""
    time_scale_s: float = 60.0
    """Time normalisation of the control path: the time channel is ``t / time_scale_s``."""
    field_scale: float = 1.0
    """The vector field is ``field_scale * tanh(MLP(z))``: bounds its entries by ``field_scale``."""
    controls: bool = True
    """Drive the CDE by the controls; ``False`` is the ``node_no_controls`` ablation (time channel only)."""
    unicycle_prior: bool = False
    """per_robot with a 4-d latent read as the pose features ``(x, y, cos, sin)`` of the robot's initial
    frame: add the exact unicycle field ``dx = cos dD, dy = sin dD, dcos = -sin dTheta, dsin = cos dTheta``
    to the learnt one, which then models the deviation from the unicycle (needs ``ae_skip``).
    Ignored by the joint layout and by ``controls = false`` (so one profile serves every layout)."""
    joint_unicycle_prior: bool = False
    """joint with a latent of 4 per robot read as every robot's pose features ``(x, y, cos, sin)``
    (site frame, normalised): add the unicycle field of each robot, driven by its own distance and
    heading channels, as a block-diagonal ``(4N, 1 + 2N)`` field; the learnt MLP, which sees the whole
    fleet's latent, models the deviation (needs ``ae_skip``). Off by default: the paper's joint
    model has no prior. Ignored by per_robot and by ``controls = false``."""
    field_inputs: str = "latent"
    """What the vector field's MLP sees: ``latent`` (the paper: ``f(z)``) or
    ``latent_controls`` (per_robot with controls; ignored by joint and ``controls = false``, so one
    profile serves every layout: also the current controls ``X'(t)`` read from the path's
    spline, scaled by their train stds, and the robot's site-frame heading as ``cos, sin`` of
    ``theta`` and ``4 theta``: a CDE is linear in ``dX``, so ``f(z)`` alone cannot express slip only
    while turning, or a rest that snaps; the site heading lets it learn grid-aligned aisles)."""
    field_heading: bool = True
    """With ``field_inputs = latent_controls``: the field also sees the site heading (``cos, sin`` of ``theta``
    and ``4 theta``); ``False`` is the ``pincode_no_heading`` ablation (the current controls only)."""
    pred_loss: str = "mse"
    """L_pred: ``mse`` (the paper: squared position + heading error, dominated by the late steps) or
    ``distance`` (Euclidean position error + absolute heading error, the quantity ADE averages) or
    ``relative`` (each step's errors divided by the unicycle's at that step: every horizon counts alike) or
    ``position`` (the Euclidean position error alone: ADE, with no price on the heading)."""
    physics_rule: str = "euler"
    """Discretisation of L_uni: ``euler`` (the paper: forward differences against ``v_t cos th_t``) or
    ``trapezoid`` (the chord of each step against the trapezoid-averaged controls at the mid heading,
    as the control path and the unicycle baseline integrate: zero on exact constant-control arcs)."""
    zero_init_field: bool = False
    """Zero-initialise the vector field's last layer (the latent starts constant; DESIGN §5 hint)."""
    interaction: bool = False
    """per_robot only: add pooled features of nearby robots' latents to each robot's vector field input."""
    interaction_radius_m: float = 10.0
    """Distance scale of the interaction weights ``exp(-d / radius)`` between robots at t = 0 [m]."""
    interaction_features: int = 8
    """Width of the per-neighbour message pooled by the interaction term."""
    history_s: int = 0
    """per_robot: seconds of each robot's logged past before the window (poses and odometry) that a
    history encoder (:mod:`pincode.model.history`) turns into a context the vector field sees, so
    the model can tell a robot's own odometry scale and bias; 0: none (the paper's setting). Needs a
    dataset built with ``[dataset] history_s`` at least this long, and every forecast then needs the
    robots' history."""
    history_hidden: int = 32
    """Width of the history encoder's MLPs."""
    history_features: int = 8
    """Width K of the history context."""
    history_correction: bool = False
    """With ``history_s``: the encoder also corrects each robot's controls (speed scale, turn-rate scale
    and bias, starting at none) before the control path is built (:mod:`pincode.model.history`)."""
    history_calibration: bool = False
    """With ``history_s``: correct each robot's controls by its odometry calibration fitted on its own
    history (a ridge fit toward the fleet's train-day calibration, :mod:`pincode.model.online_calibration`)
    before the learnt parts see them."""
    calibrate_controls: bool = True
    """With ``history_calibration``: apply the online fit to the controls (``v a``, ``omega b + c``). False:
    the fit still informs the history context, but the controls go to the learnt correction as given.
    Right for logged odometry (the fit is of that odometry's error); a model for known inputs reads the
    plans' references, the intended motion rather than an odometry reading, so the known stage sets
    it from ``[train] calibrate_references`` (:func:`pincode.train.stages.train_known`)."""
    reference_reader: int = 0
    """Width of the reference reader (:mod:`pincode.model.reference_reader`): a small non-causal convolution
    over each robot's whole reference sequence (and its history context) that corrects the controls before
    the control path is built (a plan's reference is the intended motion: robots start before it, slow before
    its stops); zero at initialisation. 0: none (the paper's setting). Ignored by ``controls = false``."""
    idle_channel: bool = False
    """per_robot with controls: a fourth control-path channel, the time after the controls' last motion over the
    horizon (:func:`~pincode.model.control_path.idle_after_motion`: for known-at-t0 references, after the plans
    known at the start end), with its own column of the field and, with ``field_inputs = latent_controls``, its
    rate as a field input: what a robot does once its known plans end is then not what it does at a planned
    stop. Ignored by joint and ``controls = false``."""
    plan_context: bool = False
    """per_robot with controls: each robot's plan context (:mod:`pincode.data.plan_context`: the kind of its
    known plan's last waypoint and when it is planned) joins the history context that the field and the
    reference reader read, so what follows the end of a known plan can depend on what ends there (a fetch
    is followed by a carry, a park by nothing). A forecast without it reads "nothing known". Ignored by
    joint and ``controls = false``."""
    site_position: bool = False
    """per_robot with controls: each robot's start position in the site's frame, ``/ pos_std`` (what every learned
    baseline's initial state holds), joins the context the field and the reader read, so where a robot heads
    once its known plan ends (the stations, its home bay) can depend on where it is. Ignored by joint and
    ``controls = false``."""
    after_plan_head: int = 0
    """per_robot with controls: width of the after-plan head (:mod:`pincode.model.after_plan`), a learnt drift
    added to the decoded positions over the samples after the controls' last motion (for known-at-t0 references,
    after the plans known at the start end), read from the context the field reads and the time since the end;
    zero at initialisation and never moving a sample before the end. 0: none. Ignored by joint and
    ``controls = false``."""
    w_pred: float = 1.0
    """Weight of L_pred (position MSE plus wrapped heading error)."""
    w_uni: float = 10.0
    """Weight of L_uni (unicycle residual of the predicted trajectory against the reference controls)."""
    w_acc: float = 10.0
    """Weight of L_acc (squared change of predicted speed between steps)."""
    ablation: str = ""
    """``""`` (the model itself) or the ablation this config is (a key of :data:`ABLATIONS`: ``no_physics``,
    ``no_prior``, ``no_controls``, ``no_controls_no_physics``, ``no_history``, ``no_calibration``,
    ``no_heading``); checked against the switches it names (:func:`pincode.model.ablations.ablate`)."""

    def __post_init__(self) -> None:
        require_one_of(self, "layout", LAYOUTS)
        require_at_least(
            self,
            1,
            "n_robots",
            "latent_per_robot",
            "ae_hidden",
            "field_hidden",
            "field_hidden_layers",
            "interaction_features",
        )
        require(self.ae_layers >= 2, f"ae_layers: must be >= 2 (input and output layer), got {self.ae_layers}")
        require(0 < self.step_s <= 10, f"step_s: must be in (0, 10] seconds, got {self.step_s}")
        require_one_of(self, "solver", SOLVERS)
        require_positive(self, "field_scale", "interaction_radius_m")
        require_positive(self, "time_scale_s", unit=" seconds")
        require(
            not (self.interaction and self.layout == "joint"),
            "interaction: only the per_robot layout has an interaction term (the joint latent already mixes robots)",
        )
        require(
            not self.uses_unicycle_prior or (self.latent_per_robot == 4 and self.ae_skip),
            "unicycle_prior: needs latent_per_robot = 4 and ae_skip = true (the latent read as pose features)",
        )
        require(
            not self.uses_joint_unicycle_prior or (self.latent_per_robot == 4 and self.ae_skip),
            "joint_unicycle_prior: needs latent_per_robot = 4 and ae_skip = true (the latent read as pose features)",
        )
        require(
            isinstance(self.history_s, int) and 0 <= self.history_s <= 3600,
            f"history_s: must be an integer in [0, 3600] seconds, got {self.history_s!r}",
        )
        require(
            not (self.history_s and self.layout == "joint"),
            "history_s: only the per_robot layout has a history encoder so far (set history_s = 0 for joint)",
        )
        require(
            self.history_hidden >= 1 and self.history_features >= 1,
            f"history_hidden, history_features: must be >= 1, got {self.history_hidden}, {self.history_features}",
        )
        require(
            isinstance(self.reference_reader, int) and 0 <= self.reference_reader <= 1024,
            f"reference_reader: must be an integer width in [0, 1024] (0: none), got {self.reference_reader!r}",
        )
        require(
            isinstance(self.after_plan_head, int) and 0 <= self.after_plan_head <= 1024,
            f"after_plan_head: must be an integer width in [0, 1024] (0: none), got {self.after_plan_head!r}",
        )
        require_at_least(self, 0, "w_pred", "w_uni", "w_acc")
        require(self.w_pred + self.w_uni + self.w_acc > 0, "w_pred, w_uni, w_acc: at least one must be > 0")
        require_one_of(self, "field_inputs", FIELD_INPUTS)
        require(
            not self.uses_path_features or (self.latent_per_robot == 4 and self.ae_skip),
            "field_inputs = latent_controls: needs latent_per_robot = 4 and ae_skip = true (the heading is read "
            "from the latent's pose features)",
        )
        require_one_of(self, "pred_loss", PRED_LOSSES)
        require_one_of(self, "physics_rule", PHYSICS_RULES)
        require(
            self.ablation in ("", *ABLATIONS), f"ablation: {self.ablation!r} is not one of '', {', '.join(ABLATIONS)}"
        )
        prior = self.uses_unicycle_prior or self.uses_joint_unicycle_prior
        require(
            self.ablation != "no_physics" or (not self.physics and not prior),
            "ablation no_physics: needs w_uni = w_acc = 0 and no unicycle prior",
        )
        require(
            self.ablation != "no_prior" or (self.physics and not prior),
            "ablation no_prior: needs the physics losses (w_uni or w_acc > 0) and no unicycle prior",
        )
        require(self.ablation != "no_controls" or not self.controls, "ablation no_controls: needs controls = false")
        require(
            self.ablation != "no_controls_no_physics" or (not self.controls and not self.physics),
            "ablation no_controls_no_physics: needs controls = false and w_uni = w_acc = 0",
        )
        require(self.ablation != "no_history" or not self.uses_history, "ablation no_history: needs history_s = 0")
        require(
            self.ablation != "no_calibration" or (self.uses_history and not self.history_calibration),
            "ablation no_calibration: needs history_s > 0 and history_calibration = false",
        )
        require(
            self.ablation != "no_heading" or not self.field_heading, "ablation no_heading: needs field_heading = false"
        )
        require(
            self.ablation != "no_reader" or not self.reference_reader, "ablation no_reader: needs reference_reader = 0"
        )

    @property
    def latent_size(self) -> int:
        """Size of the latent state the CDE integrates (per robot for per_robot, for the fleet for joint)."""
        return self.latent_per_robot * (self.n_robots if self.layout == "joint" else 1)

    @property
    def uses_unicycle_prior(self) -> bool:
        """Whether the vector field includes the unicycle prior (per_robot with controls only)."""
        return self.unicycle_prior and self.layout == "per_robot" and self.controls

    @property
    def uses_joint_unicycle_prior(self) -> bool:
        """Whether the joint vector field includes the fleet's block-diagonal unicycle prior."""
        return self.joint_unicycle_prior and self.layout == "joint" and self.controls

    @property
    def uses_path_features(self) -> bool:
        """Whether the field reads ``X'(t)`` and the site heading (per_robot with controls only)."""
        return self.field_inputs == "latent_controls" and self.layout == "per_robot" and self.controls

    @property
    def uses_heading_features(self) -> bool:
        """Whether the field reads the site heading (path features with ``field_heading``)."""
        return self.uses_path_features and self.field_heading

    @property
    def uses_reference_reader(self) -> bool:
        """Whether the controls pass the reference reader (``reference_reader > 0`` with controls: without a
        control path there is nothing to read)."""
        return self.reference_reader > 0 and self.controls

    @property
    def uses_idle_channel(self) -> bool:
        """Whether the control path has the idle channel (per_robot with controls only)."""
        return self.idle_channel and self.layout == "per_robot" and self.controls

    @property
    def uses_plan_context(self) -> bool:
        """Whether the model reads each robot's plan context (per_robot with controls only)."""
        return self.plan_context and self.layout == "per_robot" and self.controls

    @property
    def uses_site_position(self) -> bool:
        """Whether the model reads each robot's start position in the site's frame (per_robot with controls only)."""
        return self.site_position and self.layout == "per_robot" and self.controls

    @property
    def uses_after_plan_head(self) -> bool:
        """Whether the forecast passes the after-plan head (per_robot with controls only)."""
        return self.after_plan_head > 0 and self.layout == "per_robot" and self.controls

    @property
    def uses_history(self) -> bool:
        """Whether the model reads each robot's history before the window (per_robot, ``history_s > 0``)."""
        return self.history_s > 0 and self.layout == "per_robot"

    @property
    def physics(self) -> bool:
        """Whether any physics term is on (``False`` is the ``pincode_no_physics`` ablation)."""
        return self.w_uni > 0 or self.w_acc > 0

    @property
    def name(self) -> str:
        """The forecaster name used in evaluation JSON (DESIGN §6)."""
        if self.ablation:
            return ABLATIONS[self.ablation]
        if not self.controls:
            return "node_no_controls"
        if not self.physics:
            return "pincode_no_physics"
        return f"pincode_{self.layout}"
