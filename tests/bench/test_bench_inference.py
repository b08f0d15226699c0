"""``pincode bench inference``: bf16 only where the CPU has it, the torchcde reference, the champion, progress.

Never a timing as a pass criterion: structure, keys, and relations that a wrong number would break.
"""

from __future__ import annotations

import io
import json
import math
import re
import subprocess
import sys
import time
from dataclasses import replace

import pytest
import torch

from pincode.bench import inference, machine, peak
from pincode.bench.inference import BENCH_STATS, PAPER_MODEL, InferenceCase, run_inference_bench, synthetic_inputs
from pincode.bench.progress import BenchProgress
from pincode.bench.report import format_tables
from pincode.bench.timing import timed_runs
from pincode.bench.torchcde_reference import TorchcdeReference
from pincode.core import cpu
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.settings import Settings

UNSUPPORTED = "unsupported on this CPU (no amx_bf16/avx512_bf16 flag)"
DEMO_MODEL = Settings.load(inference.CHAMPION_PROFILE).stage.model
"""The champion's profile ``[model]``, as ``pincode bench`` passes it."""

TINY = InferenceCase(
    batch=4, horizon_s=5, repeats=1, peak_n=64, warmup_batch=2, train_s=1.0, ade_batch=4, latency=False
)


def _small_joint(seed: int = 0, **overrides) -> PINCoDE:
    torch.manual_seed(seed)
    return PINCoDE(replace(PAPER_MODEL, ae_hidden=32, field_hidden=32, **overrides), BENCH_STATS).eval()


# --- bf16 support from the CPU flags -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("flags", "native", "found"),
    [
        ({"sse2", "avx2", "fma"}, False, ()),  # this project's AMD EPYC
        ({"avx2", "avx512f", "avx512_vnni"}, False, ()),  # AVX-512 without its bf16 extension
        ({"avx2", "avx512f", "avx512_bf16"}, True, ("avx512_bf16",)),  # Cooper Lake, Zen 4
        ({"avx512_bf16", "amx_tile", "amx_bf16"}, True, ("amx_bf16", "avx512_bf16")),  # Sapphire Rapids
    ],
)
def test_bf16_support_reads_the_flags(flags, native, found):
    """Pass: native exactly when amx_bf16 or avx512_bf16 is a flag; the reason says which (or that none is)."""
    support = machine.bf16_support(frozenset(flags))
    assert (support.native, support.flags) == (native, found)
    assert support.reason == (f"native ({', '.join(found)})" if native else UNSUPPORTED)


def test_cpu_flags_come_from_the_first_flags_line(monkeypatch):
    """Pass: the flags of /proc/cpuinfo's first ``flags`` line; unreadable flags count as unsupported."""
    text = "processor\t: 0\nmodel name\t: Fake CPU\nflags\t\t: fpu avx2 amx_bf16\n\nprocessor\t: 1\nflags\t\t: fpu\n"
    monkeypatch.setattr(cpu, "_cpuinfo_text", lambda: text)
    assert machine.cpu_flags() == frozenset({"fpu", "avx2", "amx_bf16"})
    assert machine.cpu_model() == "Fake CPU"
    assert machine.bf16_support().native
    info = machine.machine_info()
    assert info["cpu_flags"] == ["avx2", "amx_bf16"] and info["bf16"]["native"] is True
    monkeypatch.setattr(cpu, "_cpuinfo_text", lambda: None)
    assert machine.cpu_flags() is None
    support = machine.bf16_support()
    assert not support.native and support.reason.startswith("unsupported on this CPU (its flags could not be read")


def test_bf16_peak_probe_refuses_an_emulated_cpu(monkeypatch):
    """Pass: without a bf16 flag the probe raises instead of timing the emulation; fp32 still measures."""
    monkeypatch.setattr(cpu, "cpu_flags", lambda: frozenset({"avx2"}))
    with pytest.raises(ValueError, match=re.escape(UNSUPPORTED)):
        peak.matmul_flops_per_s(32, torch.bfloat16, repeats=1)
    assert peak.matmul_flops_per_s(32, torch.float32, repeats=1) > 0


class _Recorder:
    """Wraps the bench's timing, peak probe and forecasts to see what ran, and in which precision."""

    def __init__(self, monkeypatch) -> None:
        self.timed: list[str] = []
        self.peak_dtypes: list[torch.dtype] = []
        self.autocast_forecasts = 0
        self.forecasts = 0
        real_timed, real_peak = inference.timed_runs, inference.matmul_flops_per_s

        def timed(fns, repeats=3, on_run=None):
            self.timed.extend(fns)
            return real_timed(fns, repeats, on_run)

        def probe(n=2048, dtype=torch.float32, **kwargs):
            self.peak_dtypes.append(dtype)
            return real_peak(n, dtype, **kwargs)

        monkeypatch.setattr(inference, "timed_runs", timed)
        monkeypatch.setattr(inference, "matmul_flops_per_s", probe)
        for cls in (PINCoDE, TorchcdeReference):
            monkeypatch.setattr(cls, "forecast", self._watch(cls.forecast))

    def _watch(self, forecast):
        def watched(model, *args, **kwargs):
            self.forecasts += 1
            self.autocast_forecasts += torch.is_autocast_enabled("cpu")
            return forecast(model, *args, **kwargs)

        return watched


def test_unsupported_cpu_never_runs_bf16(monkeypatch):
    """Pass: with the flags of an AVX2-only CPU nothing bf16 is timed, probed, run or trained; the JSON's
    ``bf16`` is the reason, the progress says it was skipped, and the fp32 figures are all there."""
    monkeypatch.setattr(cpu, "cpu_flags", lambda: frozenset({"avx2", "fma", "avx512f"}))
    monkeypatch.setattr(
        inference, "train_briefly", lambda *a, **k: pytest.fail("trained a model for an unmeasured bf16")
    )
    seen = _Recorder(monkeypatch)
    progress = BenchProgress("bench inference", enabled=False)
    result = run_inference_bench(TINY, quick=True, champion=DEMO_MODEL, progress=progress)
    assert result["bf16"] == UNSUPPORTED
    assert result["bf16_support"] == {
        "native": False,
        "flags": [],
        "needs": ["amx_bf16", "avx512_bf16"],
        "reason": UNSUPPORTED,
    }
    assert seen.timed and all(not name.startswith("bf16") for name in seen.timed), seen.timed
    assert "fp32 library" in seen.timed and "fp32 torchcde" in seen.timed
    assert seen.peak_dtypes and set(seen.peak_dtypes) == {torch.float32}
    assert seen.forecasts > 0 and seen.autocast_forecasts == 0
    assert any("bf16: skipped, " + UNSUPPORTED in line for line in progress.lines)
    assert {"median_s", "peak_fraction", "torchcde", "x_torchcde", "x_matmul_bound"} <= set(result["fp32"])


def test_supported_cpu_times_bf16_and_its_ade_change(monkeypatch):
    """Pass: with an avx512_bf16 flag the bf16 library and torchcde forecasts are timed and probed, some
    forecasts run under autocast, and the ADE change is measured on weights trained in the bench
    (at least 3 steps): non-zero (autocast was applied) and below half a metre."""
    monkeypatch.setattr(cpu, "cpu_flags", lambda: frozenset({"avx2", "avx512f", "avx512_bf16"}))
    torch.set_num_threads(1)
    seen = _Recorder(monkeypatch)
    result = run_inference_bench(TINY, quick=True, champion=DEMO_MODEL)
    assert {"bf16 library", "bf16 torchcde", "fp32 library", "fp32 torchcde"} <= set(seen.timed)
    assert torch.bfloat16 in seen.peak_dtypes
    assert seen.autocast_forecasts > 0
    bf16 = result["bf16"]
    assert isinstance(bf16, dict) and {"median_s", "peak_fraction", "ade_change"} <= set(bf16)
    assert bf16["peak_fraction"] == pytest.approx(bf16["flops_per_s"] / bf16["matmul_peak_flops_per_s"])
    steps = re.match(
        r"trained in the bench: profile demo \[model\] \(quick widths\), (\d+) steps in ", bf16["ade_model"]
    )
    assert steps and int(steps.group(1)) >= 3, bf16["ade_model"]
    assert math.isfinite(bf16["ade_fp32_m"]) and bf16["ade_fp32_m"] > 0
    assert bf16["ade_change"] == pytest.approx(abs(bf16["ade_bf16_m"] - bf16["ade_fp32_m"]) / bf16["ade_fp32_m"])
    # autocast applied (a change), and bf16's 8-bit mantissa on positions of metres (not metres of error)
    assert 0 < abs(bf16["ade_bf16_m"] - bf16["ade_fp32_m"]) < 0.5


def test_bf16_ade_change_needs_trained_weights(monkeypatch):
    """Pass: no model and no training time: the ADE change is None and the note says what is missing;
    a given model is used as it is (no training)."""
    monkeypatch.setattr(inference, "train_briefly", lambda *a, **k: pytest.fail("trained although a model was given"))
    untrained = inference.bf16_ade_change(None, replace(TINY, train_s=0.0), DEMO_MODEL, quick=True)
    assert untrained["ade_change"] is None and untrained["ade_model"].startswith("needs trained weights")
    given = inference.bf16_ade_change(_small_joint(), TINY, DEMO_MODEL, quick=True)
    assert given["ade_model"].startswith("the given trained model (pincode_joint")
    assert given["ade_change"] >= 0 and given["ade_fp32_m"] > 0


# --- the plain torchcde reference ----------------------------------------------------------------------


@pytest.mark.parametrize("field_scale", [1.0, 2.0])
def test_torchcde_reference_is_the_library_forecast(field_scale):
    """Pass: the reference (copied weights, plain torchcde) gives the library's poses within 1e-5 m and its
    phases are timed; a model with other weights differs by more than 1 mm (the check is not vacuous)."""
    model = _small_joint(field_scale=field_scale)
    reference = TorchcdeReference(model)
    pose0, controls, _ = synthetic_inputs(3, 10, 8, seed=1)
    with torch.no_grad():
        ours, theirs = model.forecast(pose0, controls, 1.0), reference.forecast(pose0, controls, 1.0)
        other = _small_joint(seed=1, field_scale=field_scale).forecast(pose0, controls, 1.0)
    assert theirs.shape == ours.shape == (3, 10, 9, 3)
    assert inference.max_pose_difference(ours, theirs)["position_m"] < 1e-5
    assert inference.max_pose_difference(ours, theirs)["heading_rad"] < 1e-5
    assert inference.max_pose_difference(ours, other)["position_m"] > 1e-3
    assert set(reference.last_seconds) == {"encode", "path", "solve", "decode"}
    assert all(s >= 0 for s in reference.last_seconds.values())


def test_torchcde_reference_only_for_the_paper_layout():
    """Pass: per_robot and the fleet unicycle prior are refused by name (not silently mis-timed)."""
    per_robot = PINCoDE(ModelConfig(layout="per_robot", ae_hidden=8, field_hidden=8), BENCH_STATS)
    with pytest.raises(ValueError, match="only the joint layout"):
        TorchcdeReference(per_robot)
    prior = PINCoDE(
        replace(PAPER_MODEL, ae_hidden=8, field_hidden=8, latent_per_robot=4, ae_skip=True, joint_unicycle_prior=True),
        BENCH_STATS,
    )
    with pytest.raises(ValueError, match="joint_unicycle_prior=True"):
        TorchcdeReference(prior)


# --- timing and progress ---------------------------------------------------------------------------------


def test_timed_runs_take_turns():
    """Pass: a, b, b, a, a, b (turns, the order reversed every other round) with 1-based repeats reported
    after each run; one summary per function, in the order given."""
    calls, reports = [], []
    out = timed_runs(
        {"a": lambda: calls.append("a"), "b": lambda: calls.append("b")},
        3,
        on_run=lambda name, r, n, s: reports.append((name, r, n)),
    )
    assert calls == ["a", "b", "b", "a", "a", "b"]
    assert reports == [("a", 1, 3), ("b", 1, 3), ("b", 2, 3), ("a", 2, 3), ("a", 3, 3), ("b", 3, 3)]
    assert list(out) == ["a", "b"]
    assert all(0 <= t["min_s"] <= t["median_s"] <= t["max_s"] for t in out.values())


def test_progress_eta_from_the_plan():
    """Pass: a step that ran is extrapolated at its own mean, one that has not at its work times the
    seconds per unit of work so far; every line names step, repeat and ETA, and ends with ``done``."""
    stream = io.StringIO()
    progress = BenchProgress("bench x", stream=stream)
    progress.plan("a", runs=2, work=1.0)
    progress.plan("b", runs=2, work=2.0)
    assert progress.eta_s() is None
    progress.done("a", 1.0, 1, 2)
    assert progress.eta_s() == pytest.approx(1.0 + 2 * 2.0)
    progress.done("a", 3.0, 2, 2)
    assert progress.eta_s() == pytest.approx(2 * (2.0 * 2.0))  # 4 s over 2 units of work: 2 s per unit
    progress.done("b", 5.0, 1, 2)
    progress.done("b", 5.0, 2, 2)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("bench x [1/2] a: repeat 1/2 1 s | ") and "ETA 5.0s" in lines[0]
    assert lines[2].startswith("bench x [2/2] b: repeat 1/2 5 s | ") and "ETA 5.0s" in lines[2]
    assert lines[-1].endswith("elapsed, done") and lines == progress.lines


def test_pipeline_and_training_benches_report_each_run(monkeypatch, tmp_path):
    """Pass: the pipeline bench prints a line per case and the training bench per horizon, precision,
    repeat and DDP, each with its position in the plan (the runs themselves are stubbed)."""
    from pincode.bench import pipeline, training

    fake_case = {"rows": 10, "total_s": 1.0, "cpu_s": {"ingest": None, "dataset": None}}
    monkeypatch.setattr(
        pipeline, "run_case", lambda days, robots, *a, **k: {**fake_case, "days": days, "robots": robots}
    )
    progress = BenchProgress("bench pipeline", enabled=False)
    pipeline.run_pipeline_bench([1, 2], [3], tmp_path, progress=progress)
    assert [line.split(":")[0] for line in progress.lines] == [
        "bench pipeline [1/2] 1 d x 3 robots",
        "bench pipeline [2/2] 2 d x 3 robots",
    ]

    befores = []

    def fake(profile, horizon, precision, steps, batch, *a, solver=None, before=False, **k):
        if before:
            befores.append((horizon, steps, batch))
        return 2.0 if before else 4.0 if solver == "torchcde" else 8.0

    monkeypatch.setattr(training, "windows_per_s", fake)
    monkeypatch.setattr(training, "ddp_windows_per_s", lambda *a, **k: 5.0)
    monkeypatch.setattr(training, "bf16_support", lambda: machine.bf16_support(frozenset({"avx512_bf16"})))
    progress = BenchProgress("bench training", enabled=False)
    out = training.run_training_bench(
        Settings.load("demo").stage, "demo", horizons_s=(10, 20), repeats=2, layout="per_robot", progress=progress
    )
    assert out["windows_per_s"] == {"fp32": 8.0, "bf16": 8.0, "ddp2": 5.0}
    assert (out["solver"], out["torchcde_windows_per_s"], out["speedup_over_torchcde"]) == ("fixed_rk4", 4.0, 2.0)
    assert out["before_after"]["by_horizon_s"] == {
        h: {"before": 2.0, "after": 8.0, "speedup": 4.0} for h in ("10", "20")
    }
    assert (out["batch"], out["before_after"]["before"]["batch"]) == (128, 16)  # the demo's [train.cde] batch
    # the before trains as many windows as the after: 3 steps of 128 = 24 steps of 16, at each horizon, each repeat
    assert befores == [(10, 24, 16), (10, 24, 16), (20, 24, 16), (20, 24, 16)]
    assert len(progress.lines) == 2 * 2 * 2 + 2 * 2 + 2 + 1
    assert progress.lines[0].startswith("bench training [1/8] 10 s fp32: repeat 1/2 ")
    assert progress.lines[8].startswith("bench training [5/8] 10 s before: repeat 1/2 ")
    assert progress.lines[-3].startswith("bench training [7/8] 10 s solver torchcde: repeat 1/2 ")
    assert progress.lines[-1].startswith("bench training [8/8] 10 s DDP 2 processes: ") and "done" in progress.lines[-1]


def test_the_training_bench_never_times_bf16_without_native_bf16(monkeypatch):
    """Pass: on a CPU without amx_bf16/avx512_bf16 no bf16 case runs; its entries are the reason."""
    from pincode.bench import training

    seen = []

    def fake(profile, horizon, precision, *a, **k):
        seen.append(precision)
        return 8.0

    monkeypatch.setattr(training, "windows_per_s", fake)
    monkeypatch.setattr(training, "ddp_windows_per_s", lambda *a, **k: 5.0)
    monkeypatch.setattr(training, "bf16_support", lambda: machine.bf16_support(frozenset({"avx2", "fma"})))
    out = training.run_training_bench(Settings.load("demo").stage, "demo", horizons_s=(10, 20), repeats=1)
    assert seen == ["fp32"] * 5  # two horizons, their befores, then torchcde
    reason = "unsupported on this CPU (no amx_bf16/avx512_bf16 flag)"
    assert out["windows_per_s"]["bf16"] == reason and out["by_horizon_s"]["20"] == {"bf16": reason, "fp32": 8.0}
    assert out["bf16_support"]["native"] is False
    assert "unsupported on this CPU" in format_tables({"machine": machine.machine_info(), "training": out})


# --- the command, end to end ---------------------------------------------------------------------------


def test_inference_command_quick_json_table_and_progress(tmp_path):
    """Pass: the quick run's sizes; the DESIGN §8 keys; per timed forecast 0 < min <= median <= max <
    the command's wall time; throughputs, peak fraction, matmul bound and torchcde ratios are the
    figures they are derived from; library and torchcde gave the same poses; bf16 is the reason
    string where the CPU lacks native bf16 (a timed object where it has it); the champion is per_robot
    at the same batch; stderr carries a line per run with step, repeat and ETA, stdout the table."""
    out = tmp_path / "inf.json"
    started = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "pincode", "bench", "inference", "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    wall = time.monotonic() - started
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert {"cpu", "cores", "torch", "threads", "cpu_flags", "bf16"} <= set(data["machine"])
    inf = data["inference"]
    assert (inf["batch"], inf["robots"], inf["horizon_s"], inf["quick"]) == (16, 10, 10, True)
    work = 16 * 10 * 10
    fp32 = inf["fp32"]
    for timing in (fp32, fp32["torchcde"], inf["champion"]["fp32"]):
        assert 0 < timing["min_s"] <= timing["median_s"] <= timing["max_s"] < wall
        assert timing["robot_seconds_per_s"] == pytest.approx(work / timing["median_s"])
    assert fp32["flops_per_s"] == pytest.approx(inf["flops_per_forward"] / fp32["median_s"])
    # ratios of two timings (peak fraction, x matmul bound, x torchcde) are what the bench prints and
    # docs/benchmarks.md reports; here only that each is the ratio of the figures it names (two
    # timings on a loaded machine may come out either way round)
    assert fp32["peak_fraction"] == pytest.approx(fp32["flops_per_s"] / fp32["matmul_peak_flops_per_s"])
    assert math.isfinite(fp32["peak_fraction"]) and fp32["peak_fraction"] > 0
    assert fp32["matmul_bound_s"] == pytest.approx(inf["flops_per_forward"] / fp32["matmul_peak_flops_per_s"])
    assert fp32["x_matmul_bound"] == pytest.approx(fp32["median_s"] / fp32["matmul_bound_s"])
    assert fp32["x_torchcde"] == pytest.approx(fp32["median_s"] / fp32["torchcde"]["median_s"])
    assert fp32["x_torchcde_cpu"] == pytest.approx(fp32["cpu_median_s"] / fp32["torchcde"]["cpu_median_s"])
    assert fp32["x_matmul_bound_cpu"] == pytest.approx(fp32["cpu_median_s"] / inf["threads"] / fp32["matmul_bound_s"])
    assert inf["threads"] == data["machine"]["threads"]
    assert (
        0 < fp32["solve_median_s"] < fp32["median_s"]
        and 0 < fp32["torchcde"]["solve_median_s"] < fp32["torchcde"]["median_s"]
    )
    assert fp32["max_difference_vs_torchcde"]["position_m"] < 1e-4
    for other in fp32.get("other_solvers", {}).values():
        assert other["max_difference_vs_torchcde"]["position_m"] < 1e-4
        assert other["x_torchcde"] == pytest.approx(other["median_s"] / fp32["torchcde"]["median_s"])
    targets = inf["targets"]
    assert targets["x_torchcde_met"] == (fp32["x_torchcde"] <= 1.0)
    assert targets["x_matmul_bound_met"] == (fp32["x_matmul_bound"] <= 1.3)
    champion = inf["champion"]
    assert champion["layout"] == "per_robot" and (champion["batch"], champion["robots"]) == (16, 10)
    support = machine.bf16_support()
    assert data["machine"]["bf16"] == support.to_dict()
    if support.native:
        assert {"median_s", "peak_fraction", "ade_change"} <= set(inf["bf16"])
    else:
        assert inf["bf16"] == UNSUPPORTED
        assert re.search(r"^\s+bf16\s+not run: no native bf16", done.stdout, re.M)
        assert f"bf16: {UNSUPPORTED}" in done.stdout
    assert "robot-s/s" in done.stdout and "champion per_robot" in done.stdout and "plain torchcde" in done.stdout
    runs = re.findall(
        r"^bench inference \[(\d+)/(\d+)\] (fp32 library|fp32 torchcde|champion per_robot fp32): "
        r"repeat 1/1 .* \| .* elapsed, (ETA \S+|done)$",
        done.stderr,
        re.M,
    )
    assert {name for _, _, name, _ in runs} == {"fp32 library", "fp32 torchcde", "champion per_robot fp32"}, done.stderr
    assert all(int(i) <= int(n) for i, n, _, _ in runs)
    assert done.stderr.rstrip().endswith("elapsed, done")


def test_training_rates_leave_out_the_warm_up_step():
    """Pass: the first logged step (cold allocator) is not counted; the others weigh by their seconds."""
    from pincode.bench.training import steady_windows_per_s
    from pincode.train.logger import MemoryLogger

    logger = MemoryLogger()
    for step, rate in ((1, 1.0), (2, 10.0), (3, 20.0)):
        logger.log_metrics({"loss": 0.5, "windows_per_s": rate}, step)
    assert steady_windows_per_s(logger, 10) == pytest.approx(20 / 1.5)  # 20 windows in 1 s + 0.5 s
    with pytest.raises(ValueError, match="no step after the first"):
        steady_windows_per_s(MemoryLogger(), 10)
