"""Inference benchmark (DESIGN §8): the paper-size model on 2048 sequences x 10 robots x 60 s.

Reports, for fp32 and bf16 autocast: median seconds over repeats after a warm-up, robot-seconds
forecast per second, achieved FLOP/s (counted by :class:`torch.utils.flop_counter.FlopCounterMode`
on one forward pass) against this machine's matmul peak in the same precision, measured in the same
run; the ADE change of bf16 against fp32 on the same windows; and batch-1 latency for 10 robots
(joint) and 100 robots (per_robot in one call, and joint by spatial groups of 10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch
from torch.utils.flop_counter import FlopCounterMode

from pincode.bench.peak import matmul_flops_per_s
from pincode.bench.timing import median_seconds
from pincode.forecast.grouping import balanced_groups
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE

PAPER_MODEL = ModelConfig(layout="joint", n_robots=10, latent_per_robot=3, ae_hidden=512, ae_layers=5,
                          field_hidden=512, field_hidden_layers=4, step_s=1.0)
"""The paper's model: AE 5 x 512, latent 30, vector field 4 x 512 (1.1 M parameters), RK4 at 1 s."""

BENCH_STATS = {"x_mean": 50.0, "y_mean": 30.0, "pos_std": 20.0, "v_std": 0.6, "omega_std": 0.4}
"""Normalisation stats of a warehouse floor of about 100 x 60 m (only scales matter for speed)."""


@dataclass(frozen=True)
class InferenceCase:
    """What to run."""

    batch: int = 2048
    """Sequences per forward pass."""
    robots: int = 10
    """Robots per sequence (the joint model's N)."""
    horizon_s: int = 60
    """Seconds forecast."""
    repeats: int = 3
    """Timed repeats after one warm-up."""
    peak_n: int = 2048
    """Side of the square matmul that measures the peak."""


def synthetic_inputs(batch: int, robots: int, horizon_s: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Initial poses ``(B, R, 3)``, controls ``(B, R, T, 2)`` and the unicycle truth ``(B, R, T, 3)``.

    Controls are piecewise-constant speeds up to 1.5 m/s and turn rates up to 0.5 rad/s (blocks
    of 10 s), the truth their exact-enough integration at 10 substeps per second.
    """
    gen = torch.Generator().manual_seed(seed)
    steps = horizon_s + 1
    pose0 = torch.stack([torch.rand(batch, robots, generator=gen) * 100, torch.rand(batch, robots, generator=gen) * 60,
                         (torch.rand(batch, robots, generator=gen) * 2 - 1) * math.pi], dim=-1)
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


def forward_flops(model: PINCoDE, pose0: torch.Tensor, controls: torch.Tensor) -> int:
    """FLOPs of one forecast, counted on a slice of 16 sequences and scaled to the batch."""
    sub = min(16, pose0.shape[0])
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        model.forecast(pose0[:sub], controls[:sub], 1.0)
    return int(counter.get_total_flops() * pose0.shape[0] / sub)


def ade(pred: torch.Tensor, truth: torch.Tensor) -> float:
    """Mean position error over robots and t = 1..T-1 [m]."""
    return float((pred[:, :, 1:, :2] - truth[:, :, 1:, :2]).norm(dim=-1).mean())


def run_inference_bench(case: InferenceCase = InferenceCase(), model_config: ModelConfig = PAPER_MODEL,
                        model: PINCoDE | None = None, seed: int = 0, quick: bool = False) -> dict:
    """The ``inference`` object of the benchmark JSON (DESIGN §8).

    ``quick`` shrinks the model widths to 32 so the whole bench runs in seconds (tests only).
    """
    torch.manual_seed(seed)
    if quick:
        model_config = replace(model_config, ae_hidden=32, field_hidden=32)
    model = model or PINCoDE(replace(model_config, n_robots=case.robots), BENCH_STATS)
    model.eval()
    pose0, controls, truth = synthetic_inputs(case.batch, case.robots, case.horizon_s, seed)
    flops = forward_flops(model, pose0, controls)
    result: dict = {"batch": case.batch, "robots": case.robots, "horizon_s": case.horizon_s,
                    "parameters": {"total": model.n_parameters(), "vector_field": model.n_parameters("vector_field"),
                                   "autoencoder": model.n_parameters("autoencoder")},
                    "flops_per_forward": flops}
    predictions = {}
    for precision, dtype in (("fp32", torch.float32), ("bf16", torch.bfloat16)):
        def run() -> torch.Tensor:
            with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=dtype is torch.bfloat16):
                return model.forecast(pose0, controls, 1.0)
        timing = median_seconds(run, repeats=case.repeats)
        predictions[precision] = run().float()
        peak = matmul_flops_per_s(case.peak_n, dtype)
        achieved = flops / timing["median_s"]
        result[precision] = {
            **timing,
            "robot_seconds_per_s": case.batch * case.robots * case.horizon_s / timing["median_s"],
            "flops_per_s": achieved,
            "matmul_peak_flops_per_s": peak,
            "peak_fraction": achieved / peak,
        }
    ade32, ade16 = ade(predictions["fp32"], truth), ade(predictions["bf16"], truth)
    result["bf16"]["ade_fp32_m"] = ade32
    result["bf16"]["ade_bf16_m"] = ade16
    result["bf16"]["ade_change"] = abs(ade16 - ade32) / ade32 if ade32 > 0 else 0.0
    result["latency_batch1"] = batch1_latency(model_config, case.horizon_s, case.repeats, seed)
    result["quick"] = quick
    return result


def batch1_latency(model_config: ModelConfig, horizon_s: int, repeats: int, seed: int = 0) -> dict:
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

        out[str(robots)] = {"joint_grouped_s": median_seconds(grouped, repeats)["median_s"],
                            "per_robot_s": median_seconds(whole, repeats)["median_s"],
                            "groups": grouping.n_groups}
    return out
