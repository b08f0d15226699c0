"""Inference benchmark (docs/benchmarks.md): the paper-size model on 2048 sequences x 10 robots x 60 s, honestly.

In one run:

1. FLOPs of one forecast (counted by :class:`torch.utils.flop_counter.FlopCounterMode` on a slice
   of 16 sequences, scaled to the batch) and this machine's matmul peak, measured before and after
   the timings (the best of both) through both of torch's CPU matmul engines, MKL (``torch.matmul``)
   and oneDNN (:mod:`pincode.bench.onednn_peak`; the best engine is the peak, each is in
   ``fp32.matmul_peak_by_engine``, and ``x_matmul_bound_mkl`` is the bound of MKL alone, as the bench
   had it before): the peak fraction and the *matmul-bound limit*
   ``flops / peak`` [s], the time the forecast would take if every FLOP ran at the matmul peak
   (``x_matmul_bound``: wall seconds over it; ``x_matmul_bound_cpu``: CPU seconds per thread over it);
2. the paper-size joint model through the library (``PINCoDE.forecast``) beside
   :class:`~pincode.bench.torchcde_reference.TorchcdeReference`, the same weights through plain
   ``torchcde.cdeint`` (same spline, RK4, step): timed in turns after an untimed warm-up of each at
   the full batch over 2 s (every matrix shape of the timed runs; :attr:`InferenceCase.warmup_batch`),
   the ratio library / torchcde of the whole forecast (wall and CPU seconds) and of the CDE solve
   alone, and the largest difference of their poses (the check that both did the same work);
3. the same under bf16 autocast, only where the CPU has native bf16 (``amx_bf16`` or
   ``avx512_bf16``, :func:`pincode.bench.machine.bf16_support`). Elsewhere bf16 is emulated and
   many times slower than fp32; nothing bf16 runs, and the JSON's ``bf16`` is the reason
   (``"unsupported on this CPU (no amx_bf16/avx512_bf16 flag)"``);
4. the bf16 ADE change with trained weights (where bf16 is timed): a given trained model, else the
   champion's config trained here for ``train_s`` seconds on synthetic unicycle windows, else
   ``"needs trained weights"``;
5. the champion layout (``per_robot``; the demo profile's ``[model]``, or a given per_robot model):
   robot-seconds forecast per second at the same batch, beside the paper-size figure;
6. batch-1 latency for 10 robots (joint) and 100 robots (per_robot in one call, joint by spatial
   groups of 10).

Every run prints a progress line with its step, repeat and the ETA (:class:`BenchProgress`).
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass, replace

import torch
from torch.utils.flop_counter import FlopCounterMode

from pincode.bench import machine
from pincode.bench.onednn_peak import onednn_matmul_flops_per_s
from pincode.bench.peak import matmul_flops_per_s
from pincode.bench.progress import BenchProgress
from pincode.bench.timing import median_seconds, timed_runs
from pincode.bench.torchcde_reference import TorchcdeReference
from pincode.core.config import require
from pincode.core.stats import NormStats
from pincode.data.grouping import balanced_groups
from pincode.model.config import ModelConfig
from pincode.model.history import standing_history
from pincode.model.pincode_model import PINCoDE

PAPER_MODEL = ModelConfig(
    layout="joint",
    n_robots=10,
    latent_per_robot=3,
    ae_hidden=512,
    ae_layers=5,
    field_hidden=512,
    field_hidden_layers=4,
    step_s=1.0,
)
"""The paper's model: AE 5 x 512, latent 30, vector field 4 x 512 (1.1 M parameters), RK4 at 1 s."""

CHAMPION_PROFILE = "demo"
"""The profile whose ``[model]`` is the champion layout the demo trains and promotes (per_robot):
``pincode bench`` passes its ``[model]`` as ``champion`` (named in the figures' sources)."""

BENCH_STATS = NormStats(x_mean=50.0, y_mean=30.0, pos_std=20.0, v_std=0.6, omega_std=0.4)
"""Normalisation stats of a warehouse floor of about 100 x 60 m (only scales matter for speed)."""

TARGET_X_TORCHCDE = 1.0
"""Target: the library's fp32 forecast no slower than the plain torchcde one (issue 16)."""
TARGET_X_MATMUL_BOUND = 1.3
"""Target: the library's fp32 forecast within 1.3x of the matmul-bound limit (issue 16)."""


@dataclass(frozen=True)
class InferenceCase:
    """What to run."""

    batch: int = 2048
    """Sequences per forward pass (joint and champion alike)."""
    robots: int = 10
    """Robots per sequence (the joint model's N)."""
    horizon_s: int = 60
    """Seconds forecast (controls at 1 Hz)."""
    repeats: int = 3
    """Timed repeats of each model after one untimed warm-up (``warmup_batch`` x ``warmup_horizon_s``)."""
    peak_n: int = 2048
    """Side of the square matmul that measures the peak."""
    warmup_batch: int | None = None
    """Sequences of the untimed warm-up forecast (None: the full batch). At the full batch the warm-up
    meets every matrix shape of the timed runs (oneDNN creates a primitive per shape, the allocator
    grows to the batch's tensors), so the model timed first does not pay for them alone."""
    warmup_horizon_s: int = 2
    """Seconds forecast by the warm-up (the shapes of a field evaluation do not depend on it)."""
    train_s: float = 20.0
    """Seconds to train a model for the bf16 ADE change when no trained model is given (0: none is trained)."""
    ade_batch: int = 256
    """Windows the bf16 ADE change is measured on."""
    latency: bool = True
    """Also measure batch-1 latency (10 and 100 robots)."""

    def __post_init__(self) -> None:
        for name in ("batch", "robots", "horizon_s", "repeats", "peak_n", "warmup_horizon_s", "ade_batch"):
            require(getattr(self, name) >= 1, f"{name}: must be >= 1, got {getattr(self, name)}")
        require(
            self.warmup_batch is None or self.warmup_batch >= 1, f"warmup_batch: must be >= 1, got {self.warmup_batch}"
        )
        require(self.train_s >= 0, f"train_s: must be >= 0 seconds, got {self.train_s}")


def synthetic_inputs(
    batch: int, robots: int, horizon_s: int, seed: int = 0
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Initial poses ``(B, R, 3)``, controls ``(B, R, T, 2)`` and the unicycle truth ``(B, R, T, 3)``.

    Controls are piecewise-constant speeds up to 1.5 m/s and turn rates up to 0.5 rad/s (blocks
    of 10 s), the truth their exact-enough integration at 10 substeps per second.
    """
    gen = torch.Generator().manual_seed(seed)
    steps = horizon_s + 1
    pose0 = torch.stack(
        [
            torch.rand(batch, robots, generator=gen) * 100,
            torch.rand(batch, robots, generator=gen) * 60,
            (torch.rand(batch, robots, generator=gen) * 2 - 1) * math.pi,
        ],
        dim=-1,
    )
    blocks = -(-steps // 10)
    v = (torch.rand(batch, robots, blocks, generator=gen) * 1.5).repeat_interleave(10, dim=-1)[..., :steps]
    w = ((torch.rand(batch, robots, blocks, generator=gen) * 2 - 1) * 0.5).repeat_interleave(10, dim=-1)[..., :steps]
    controls = torch.stack([v, w], dim=-1)
    truth = [pose0]
    x, y, th = pose0.unbind(-1)
    for t in range(horizon_s):
        for _ in range(10):
            x = x + 0.1 * v[..., t] * torch.cos(th)
            y = y + 0.1 * v[..., t] * torch.sin(th)
            th = th + 0.1 * w[..., t]
        truth.append(torch.stack([x, y, torch.atan2(torch.sin(th), torch.cos(th))], dim=-1))
    return pose0, controls, torch.stack(truth, dim=2)


def forward_flops(model, pose0: torch.Tensor, controls: torch.Tensor) -> int:
    """FLOPs of one forecast, counted on a slice of 16 sequences and scaled to the batch.

    The count runs on one thread: it is the same on any number, and the counter's per-op Python
    overhead makes its many small kernels wait on each other's threads on a loaded machine. It runs
    with autograd on (nothing is kept: no backward follows), so the field runs as ``addmm`` kernels:
    the counter does not see the oneDNN layers of the inference path (:mod:`pincode.model.packed_mlp`),
    the same FLOPs (without this it counted 0.209 of the paper model's 1.32 TFLOP).
    """
    sub = min(16, pose0.shape[0])
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with torch.enable_grad(), FlopCounterMode(display=False) as counter:
            model.forecast(pose0[:sub], controls[:sub], 1.0, **standing_history(model, pose0[:sub]))
    finally:
        torch.set_num_threads(threads)
    return int(counter.get_total_flops() * pose0.shape[0] / sub)


def ade(pred: torch.Tensor, truth: torch.Tensor) -> float:
    """Mean position error over robots and t = 1..T-1 [m]."""
    return float((pred[:, :, 1:, :2] - truth[:, :, 1:, :2]).norm(dim=-1).mean())


def max_pose_difference(a: torch.Tensor, b: torch.Tensor) -> dict[str, float]:
    """Largest position [m] and wrapped heading [rad] difference of two ``(..., 3)`` pose tensors."""
    dth = torch.remainder(a[..., 2] - b[..., 2] + math.pi, 2 * math.pi) - math.pi
    return {"position_m": float((a[..., :2] - b[..., :2]).abs().max()), "heading_rad": float(dth.abs().max())}


class _TimedSolver:
    """Wraps a model's solver and keeps the seconds of each ``integrate`` call (the library's solve)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.seconds: list[float] = []

    def integrate(self, field, z0, path):
        start = time.perf_counter()
        out = self.inner.integrate(field, z0, path)
        self.seconds.append(time.perf_counter() - start)
        return out


def _with_solver(model: PINCoDE, solver, run):
    """``run`` with ``model.solver`` set to ``solver`` first (the backends take turns on one model)."""

    def wrapped() -> None:
        model.solver = solver
        run()

    return wrapped


def other_solvers(config: ModelConfig) -> dict:
    """The library's CDE backends other than ``config``'s, where the model offers a choice (``ModelConfig.solver``).

    Each is timed beside the default on the same model and weights; {} where there is no choice.
    """
    try:
        from pincode.model.config import SOLVERS
        from pincode.model.pincode_model import make_solver
    except ImportError:
        return {}
    current = getattr(config, "solver", None)
    out = {}
    for name in SOLVERS:
        if name == current:
            continue
        try:
            out[name] = make_solver(replace(config, solver=name))
        except (ValueError, TypeError):  # e.g. a step that does not divide the 1 s spacing
            continue
    return out


def _forecast_fn(model, pose0: torch.Tensor, controls: torch.Tensor, bf16: bool, keep: dict, key: str):
    extra = standing_history(model, pose0)

    def run() -> None:
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            keep[key] = model.forecast(pose0, controls, 1.0, **extra)

    return run


def champion_config(model: ModelConfig, quick: bool = False) -> ModelConfig:
    """The champion layout's architecture: ``model`` (the :data:`CHAMPION_PROFILE`'s ``[model]``) with the
    per_robot layout; widths 16 if ``quick``."""
    config = replace(model, layout="per_robot")
    return replace(config, ae_hidden=16, field_hidden=16) if quick else config


def train_briefly(
    config: ModelConfig,
    seconds: float,
    robots: int = 10,
    horizon_s: int = 30,
    batch: int = 32,
    seed: int = 0,
    min_steps: int = 3,
) -> tuple[PINCoDE, dict]:
    """A model of ``config`` trained for about ``seconds`` (and at least ``min_steps`` steps) on
    synthetic unicycle windows (fp32).

    A stand-in for a trained checkpoint: it moves the weights off their initialisation (so that
    bf16 rounding meets trained, not freshly initialised, weights), but it is not a model to
    forecast with (the demo's champion, ``--model``, is the real thing). Returns the model (eval
    mode) and ``{"seconds", "steps", "loss_first", "loss_last"}``.
    """
    from pincode.model.losses import weights_of
    from pincode.train.config import LoopSettings
    from pincode.train.data import TensorSource
    from pincode.train.logger import MemoryLogger
    from pincode.train.loop import train_loop
    from pincode.train.objectives import ForecastObjective

    torch.manual_seed(seed)
    config = replace(config, history_s=0)  # the synthetic windows have no past to read
    model = PINCoDE(config, BENCH_STATS)
    _, controls, truth = synthetic_inputs(16 * batch, robots, horizon_s, seed + 7)
    source = TensorSource(truth, controls, batch_size=batch, seed=seed)
    settings = LoopSettings(lr=1e-3, lr_min=1e-3, epochs=10_000, max_steps=1_000_000, eval_every=1, seed=seed)
    started = time.perf_counter()
    objective = ForecastObjective(model, weights_of(config))
    logger = MemoryLogger()

    evaluations = []  # the loop evaluates before its first step and after every step (eval_every = 1)

    def elapsed(_objective) -> dict[str, float]:
        evaluations.append(time.perf_counter() - started)
        return {"elapsed_s": evaluations[-1], "steps_done": len(evaluations) - 1}

    def out_of_time(metrics: dict[str, float]) -> bool:
        return metrics["elapsed_s"] >= seconds and metrics["steps_done"] >= min_steps

    result = train_loop(
        objective, source, settings, evaluate=elapsed, stop_when=out_of_time, logger=logger, log_every=1
    )
    model.eval()
    losses = [value for _, value in logger.series("loss")]
    return model, {
        "seconds": time.perf_counter() - started,
        "steps": result.steps,
        "loss_first": losses[0] if losses else None,
        "loss_last": losses[-1] if losses else None,
    }


def run_inference_bench(
    case: InferenceCase = InferenceCase(),
    model_config: ModelConfig = PAPER_MODEL,
    model: PINCoDE | None = None,
    seed: int = 0,
    quick: bool = False,
    trained: PINCoDE | None = None,
    *,
    champion: ModelConfig,
    progress: BenchProgress | None = None,
) -> dict:
    """The ``inference`` object of the benchmark JSON (docs/benchmarks.md; plus the torchcde reference, the champion).

    Args:
        case: sizes and repeats.
        model_config: the joint model timed (the paper's); ``model`` replaces it when given.
        seed: seeds the weights and the synthetic inputs.
        quick: widths 32 (joint) and 16 (champion) so the whole bench runs in seconds (tests only).
        trained: a trained model (an artifact) for the bf16 ADE change; if per_robot it is also the
            champion timed. None: one is trained for ``case.train_s`` seconds where bf16 is timed.
        champion: the :data:`CHAMPION_PROFILE`'s ``[model]``: the champion timed is :func:`champion_config` of it
            (untrained, unless ``trained`` is per_robot) and the one trained for the bf16 ADE change.
        progress: where each run is reported (default: collected, not printed).

    Returns:
        ``{"batch", "robots", "horizon_s", "fp32": {...}, "bf16": {...} or the reason string,
        "bf16_support", "champion", "targets", "latency_batch1", ...}``.
    """
    # 0. what runs: the models, the inputs, the precisions this CPU computes natively
    progress = progress or BenchProgress("bench inference", enabled=False)
    support = machine.bf16_support()
    precisions = ["fp32", "bf16"] if support.native else ["fp32"]
    torch.manual_seed(seed)
    if quick:
        model_config = replace(model_config, ae_hidden=32, field_hidden=32)
    model = (model or PINCoDE(replace(model_config, n_robots=case.robots), BENCH_STATS)).eval()
    reference = TorchcdeReference(model)
    others = other_solvers(model.config)
    champ = trained if trained is not None and trained.config.layout == "per_robot" else None
    champ_source = (
        "the given trained model"
        if champ is not None
        else (
            f"profile {CHAMPION_PROFILE} [model]{' (quick widths 16)' if quick else ''}, untrained weights (speed only)"
        )
    )
    champ = (champ or PINCoDE(champion_config(champion, quick), BENCH_STATS)).eval()
    pose0, controls, _ = synthetic_inputs(case.batch, case.robots, case.horizon_s, seed)
    _plan(progress, case, precisions, list(others), support)

    # 1. FLOPs of a forward and the matmul peak (probed again after the timings)
    flops = _counted(progress, "joint", model, pose0, controls)
    champ_flops = _counted(progress, "champion", champ, pose0, controls)
    for precision in precisions:
        for name in ["library", *(f"library {other}" for other in others), "torchcde"]:
            progress.plan(f"{precision} {name}", case.repeats, work=flops)
    progress.plan("champion per_robot fp32", case.repeats, work=champ_flops)
    peaks: dict[str, list[float]] = {p: [] for p in precisions}
    engines: dict[str, list[float]] = {"mkl": [], "onednn": []}
    _probe_peaks(progress, case.peak_n, peaks, engines)
    c = model.config
    result: dict = {
        "batch": case.batch,
        "robots": case.robots,
        "horizon_s": case.horizon_s,
        "model": f"joint (paper): AE {c.ae_layers} x {c.ae_hidden}, latent {c.latent_size}, vector "
        f"field {c.field_hidden_layers} x {c.field_hidden}, RK4 at {c.step_s} s",
        "parameters": {
            "total": model.n_parameters(),
            "vector_field": model.n_parameters("vector_field"),
            "autoencoder": model.n_parameters("autoencoder"),
        },
        "flops_per_forward": flops,
        "threads": torch.get_num_threads(),
        "cpu_capability": machine.cpu_capability(),
        "bf16_support": support.to_dict(),
    }
    work = case.batch * case.robots * case.horizon_s  # robot-seconds forecast by one forward

    # 2. the paper-size joint model: the library (each CDE backend) beside plain torchcde, in turns
    for precision in precisions:
        result[precision] = time_joint(model, reference, others, pose0, controls, precision, case, progress)
        for entry in [
            result[precision],
            result[precision]["torchcde"],
            *result[precision].get("other_solvers", {}).values(),
        ]:
            entry["robot_seconds_per_s"] = work / entry["median_s"]
            entry["flops_per_s"] = flops / entry["median_s"]
        result[precision]["solver"] = getattr(model.config, "solver", "torchcde")

    # 3. the champion layout at the same batch
    result["champion"] = time_champion(champ, champ_source, pose0, controls, case, progress)
    cf = result["champion"]["fp32"]
    cf.update(
        robot_seconds_per_s=work / cf["median_s"],
        flops_per_forward=champ_flops,
        flops_per_s=champ_flops / cf["median_s"],
    )

    # 4. the peak again (the best of both: the load on a shared machine drifts) and the fractions of it
    # (CPU seconds over threads against the bound: the figure that depends less on the wait for a core)
    _probe_peaks(progress, case.peak_n, peaks, engines)
    threads = torch.get_num_threads()
    for precision in precisions:
        peak, entry = max(peaks[precision]), result[precision]
        entry.update(
            matmul_peak_flops_per_s=peak,
            peak_fraction=entry["flops_per_s"] / peak,
            matmul_bound_s=flops / peak,
            x_matmul_bound=entry["median_s"] * peak / flops,
            x_matmul_bound_cpu=entry["cpu_median_s"] / threads * peak / flops,
        )
    fp32_engines = {name: max(found) for name, found in engines.items() if found}
    result["fp32"]["matmul_peak_by_engine"] = fp32_engines
    result["fp32"]["x_matmul_bound_mkl"] = result["fp32"]["median_s"] * fp32_engines["mkl"] / flops
    cf["peak_fraction"] = cf["flops_per_s"] / max(peaks["fp32"])

    # 5. bf16: its ADE change on trained weights, or the reason nothing bf16 ran
    if support.native:
        started = time.perf_counter()
        result["bf16"].update(bf16_ade_change(trained, case, champion, seed, quick))
        progress.done("bf16 ADE change", time.perf_counter() - started)
    else:
        result["bf16"] = support.reason  # nothing bf16 ran: not the forecasts, not the peak, not the ADE

    # 6. the targets, and batch-1 latency
    fp32 = result["fp32"]
    result["targets"] = {
        "x_torchcde_max": TARGET_X_TORCHCDE,
        "x_torchcde": fp32["x_torchcde"],
        "x_torchcde_met": fp32["x_torchcde"] <= TARGET_X_TORCHCDE,
        "x_matmul_bound_max": TARGET_X_MATMUL_BOUND,
        "x_matmul_bound": fp32["x_matmul_bound"],
        "x_matmul_bound_met": fp32["x_matmul_bound"] <= TARGET_X_MATMUL_BOUND,
        "x_torchcde_cpu": fp32["x_torchcde_cpu"],
        "x_matmul_bound_cpu": fp32["x_matmul_bound_cpu"],
    }
    if case.latency:
        result["latency_batch1"] = batch1_latency(model_config, case.horizon_s, case.repeats, seed, progress)
    result["quick"] = quick
    return result


def _plan(
    progress: BenchProgress, case: InferenceCase, precisions: list[str], others: list[str], support: machine.Bf16Support
) -> None:
    """Every step of :func:`run_inference_bench` in order, so that the first line already has an ETA."""
    progress.plan("count FLOPs", 2)
    progress.plan("matmul peak", 2 * len(precisions))
    for precision in precisions:
        progress.plan(f"{precision} warm-up", 2 + len(others))
        for name in ["library", *(f"library {other}" for other in others), "torchcde"]:
            progress.plan(f"{precision} {name}", case.repeats)
    if not support.native:
        progress.skip("bf16", f"{support.reason}: never run, nothing timed")
    progress.plan("champion warm-up", 1)
    progress.plan("champion per_robot fp32", case.repeats)
    if support.native:
        progress.plan("bf16 ADE change", 1)
    if case.latency:
        progress.plan("batch-1 latency", 4)


def _warmup_inputs(
    case: InferenceCase, pose0: torch.Tensor, controls: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The warm-up's poses and controls: ``case.warmup_batch`` sequences (all by default), ``warmup_horizon_s``."""
    rows = pose0.shape[0] if case.warmup_batch is None else case.warmup_batch
    return pose0[:rows], controls[:rows, :, : case.warmup_horizon_s + 1]


def _counted(progress: BenchProgress, label: str, model, pose0: torch.Tensor, controls: torch.Tensor) -> int:
    started = time.perf_counter()
    flops = forward_flops(model, pose0, controls)
    progress.done("count FLOPs", time.perf_counter() - started, note=f"{label} {flops / 1e12:.3g} TFLOP")
    return flops


def _probe_peaks(
    progress: BenchProgress, n: int, peaks: dict[str, list[float]], engines: dict[str, list[float]] | None = None
) -> None:
    """Append one matmul peak measurement per precision of ``peaks`` (only those this CPU runs natively).

    ``torch.matmul`` (MKL) for each precision; in fp32 also oneDNN (:mod:`pincode.bench.onednn_peak`),
    kept per engine in ``engines`` (``"mkl"``, ``"onednn"``), and the best of both in ``peaks["fp32"]``.
    """
    dtypes = {"fp32": torch.float32, "bf16": torch.bfloat16}
    for precision, found in peaks.items():
        started = time.perf_counter()
        rate = matmul_flops_per_s(n, dtypes[precision])
        note = f"{precision} {rate / 1e9:.4g} GFLOP/s"
        if precision == "fp32" and engines is not None:
            engines["mkl"].append(rate)
            onednn = onednn_matmul_flops_per_s(n)
            if onednn is not None:
                engines["onednn"].append(onednn)
                rate = max(rate, onednn)
                note = f"fp32 MKL {engines['mkl'][-1] / 1e9:.4g}, oneDNN {onednn / 1e9:.4g} GFLOP/s"
        found.append(rate)
        progress.done("matmul peak", time.perf_counter() - started, note=note)


def time_joint(
    model: PINCoDE,
    reference: TorchcdeReference,
    others: dict,
    pose0: torch.Tensor,
    controls: torch.Tensor,
    precision: str,
    case: InferenceCase,
    progress: BenchProgress,
) -> dict:
    """The library's forecast (its default CDE backend and ``others``) and the reference's, timed in turns.

    Each gets an untimed warm-up (:func:`_warmup_inputs`), then ``case.repeats`` timed
    runs at the full batch. Returns the library's ``{"min_s", "median_s", "max_s", "cpu_median_s",
    "solve_median_s", "x_torchcde", "x_torchcde_min", "x_torchcde_cpu", "x_torchcde_solve",
        "max_difference_vs_torchcde", "torchcde":
    {...}, "other_solvers": {name: {...}}}`` (the last only where the model has other backends).
    """
    bf16 = precision == "bf16"
    default_solver = model.solver
    solvers = {"library": _TimedSolver(default_solver), **{f"library {k}": _TimedSolver(v) for k, v in others.items()}}
    outputs: dict = {}
    fns = {
        f"{precision} {key}": _with_solver(model, timed, _forecast_fn(model, pose0, controls, bf16, outputs, key))
        for key, timed in solvers.items()
    }
    fns[f"{precision} torchcde"] = _forecast_fn(reference, pose0, controls, bf16, outputs, "torchcde")
    reference_solve: list[float] = []

    def on_run(name: str, repeat: int, repeats: int, seconds: float) -> None:
        if name.endswith("torchcde"):
            reference_solve.append(reference.last_seconds["solve"])
        progress.done(name, seconds, repeat, repeats)

    try:
        for name in fns:
            key = name.split(" ", 1)[1]
            who = reference if key == "torchcde" else model
            if who is model:
                model.solver = solvers[key]
            started = time.perf_counter()
            _forecast_fn(who, *_warmup_inputs(case, pose0, controls), bf16, {}, "-")()
            progress.done(f"{precision} warm-up", time.perf_counter() - started, note=key)
        for timed in solvers.values():
            timed.seconds.clear()  # the warm-up's solve is not a timed one
        timings = timed_runs(fns, case.repeats, on_run=on_run)
    finally:
        model.solver = default_solver
    ref = {**timings[f"{precision} torchcde"], "solve_median_s": statistics.median(reference_solve)}
    entries = {}
    for key, timed in solvers.items():
        lib = timings[f"{precision} {key}"]
        solve = statistics.median(timed.seconds)
        entries[key] = {
            **lib,
            "solve_median_s": solve,
            "x_torchcde": lib["median_s"] / ref["median_s"],
            "x_torchcde_min": lib["min_s"] / ref["min_s"],
            "x_torchcde_cpu": lib["cpu_median_s"] / ref["cpu_median_s"],
            "x_torchcde_solve": solve / ref["solve_median_s"],
            "max_difference_vs_torchcde": max_pose_difference(outputs[key].float(), outputs["torchcde"].float()),
        }
    entry = {**entries.pop("library"), "torchcde": ref}
    if entries:  # the library's other CDE backends, same model and weights
        entry["other_solvers"] = {key.split(" ", 1)[1]: value for key, value in entries.items()}
    return entry


def time_champion(
    champ: PINCoDE,
    source: str,
    pose0: torch.Tensor,
    controls: torch.Tensor,
    case: InferenceCase,
    progress: BenchProgress,
) -> dict:
    """The champion layout's forecast at the bench's batch (fp32): ``{"layout", "source", "model", ..., "fp32":
    {...}}``."""
    started = time.perf_counter()
    _forecast_fn(champ, *_warmup_inputs(case, pose0, controls), False, {}, "-")()
    progress.done("champion warm-up", time.perf_counter() - started)
    name = "champion per_robot fp32"
    timing = timed_runs(
        {name: _forecast_fn(champ, pose0, controls, False, {}, "-")},
        case.repeats,
        on_run=lambda n, r, of, s: progress.done(n, s, r, of),
    )[name]
    c = champ.config
    return {
        "layout": c.layout,
        "source": source,
        "model": f"per_robot: AE {c.ae_layers} x {c.ae_hidden}, latent {c.latent_size}, vector field "
        f"{c.field_hidden_layers} x {c.field_hidden}, RK4 at {c.step_s} s, field_inputs {c.field_inputs}",
        "solver": getattr(c, "solver", "torchcde"),
        "parameters": champ.n_parameters(),
        "batch": pose0.shape[0],
        "robots": pose0.shape[1],
        "horizon_s": controls.shape[2] - 1,
        "fp32": timing,
    }


def bf16_ade_change(
    trained: PINCoDE | None, case: InferenceCase, champion: ModelConfig, seed: int = 0, quick: bool = False
) -> dict:
    """``{"ade_fp32_m", "ade_bf16_m", "ade_change", "ade_model"}``: bf16 autocast against fp32 on trained weights.

    The weights are ``trained``'s, else :func:`champion_config` of ``champion`` (the
    :data:`CHAMPION_PROFILE`'s ``[model]``) trained for ``case.train_s`` seconds
    (:func:`train_briefly`); with neither, ``ade_change`` is None and ``ade_model`` says so.
    Measured on ``case.ade_batch`` synthetic unicycle windows of ``case.horizon_s`` (fresh seed).
    Call only where bf16 is native (the caller checks; this does not).
    """
    if trained is not None:
        model, described = trained, f"the given trained model ({trained.name}, layout {trained.config.layout})"
    elif case.train_s > 0:
        config = champion_config(champion, quick)
        model, info = train_briefly(config, case.train_s, case.robots, min(case.horizon_s, 30), seed=seed)
        losses = "" if info["loss_first"] is None else f", loss {info['loss_first']:.3g} -> {info['loss_last']:.3g}"
        described = (
            f"trained in the bench: profile {CHAMPION_PROFILE} [model]{' (quick widths)' if quick else ''}, "
            f"{info['steps']} steps in {info['seconds']:.0f} s on synthetic windows{losses} "
            "(a stand-in; --model MODEL_DIR measures the demo's champion)"
        )
    else:
        return {
            "ade_fp32_m": None,
            "ade_bf16_m": None,
            "ade_change": None,
            "ade_model": "needs trained weights: pass --model MODEL_DIR or --train-seconds > 0",
        }
    robots = model.config.n_robots if model.config.layout == "joint" else case.robots
    pose0, controls, truth = synthetic_inputs(case.ade_batch, robots, case.horizon_s, seed + 1)
    preds = {}
    for precision in ("fp32", "bf16"):
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
            preds[precision] = model.forecast(pose0, controls, 1.0, **standing_history(model, pose0)).float()
    ade32, ade16 = ade(preds["fp32"], truth), ade(preds["bf16"], truth)
    return {
        "ade_fp32_m": ade32,
        "ade_bf16_m": ade16,
        "ade_change": abs(ade16 - ade32) / ade32 if ade32 > 0 else 0.0,
        "ade_model": described,
        "ade_windows": f"{case.ade_batch} synthetic unicycle windows of {case.horizon_s} s",
    }


def batch1_latency(
    model_config: ModelConfig, horizon_s: int, repeats: int, seed: int = 0, progress: BenchProgress | None = None
) -> dict:
    """Seconds for one forecast request: 10 robots (joint) and 100 robots (per_robot; joint by groups)."""
    joint = PINCoDE(replace(model_config, layout="joint", n_robots=10), BENCH_STATS).eval()
    per_robot = PINCoDE(replace(model_config, layout="per_robot", latent_per_robot=4, n_robots=10), BENCH_STATS).eval()
    out = {}
    for robots in (10, 100):
        pose0, controls, _ = synthetic_inputs(1, robots, horizon_s, seed)
        grouping = balanced_groups(pose0[0, :, :2].numpy(), 10)
        members = torch.as_tensor(grouping.members)

        def grouped() -> torch.Tensor:
            with torch.no_grad():
                return joint.forecast(pose0[0][members], controls[0][members], 1.0)

        def whole() -> torch.Tensor:
            with torch.no_grad():
                return per_robot.forecast(pose0, controls, 1.0)

        entry = {}
        for key, fn in (("joint_grouped_s", grouped), ("per_robot_s", whole)):
            started = time.perf_counter()
            entry[key] = median_seconds(fn, repeats)["median_s"]
            if progress is not None:
                progress.done(
                    "batch-1 latency",
                    time.perf_counter() - started,
                    note=f"{robots} robots {key[:-2]}: median {entry[key]:.3g} s",
                )
        out[str(robots)] = {**entry, "groups": grouping.n_groups}
    return out
