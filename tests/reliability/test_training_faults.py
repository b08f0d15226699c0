"""Scenario 4: training killed with SIGKILL mid-epoch and inside a checkpoint write resumes to the
uninterrupted result; a NaN window or an exploding learning rate stops the stage at once.

Also proven elsewhere (referenced, not repeated): ``tests/train/test_train_loop.py`` (resume after a
simulated kill is bitwise equal, an injected NaN loss stops at its step with a finite checkpoint).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from pincode.core.stats import NormStats
from pincode.model.config import ModelConfig
from pincode.model.losses import LossWeights
from pincode.model.pincode_model import PINCoDE
from pincode.train.checkpoint import NonFiniteError, load_checkpoint
from pincode.train.config import LoopSettings
from pincode.train.data import TensorSource
from pincode.train.logger import MemoryLogger
from pincode.train.loop import train_loop
from pincode.train.objectives import ForecastObjective
from tests.model.synthetic import fleet

ROOT = Path(__file__).resolve().parents[2]
TOTAL_STEPS = 9  # 3 epochs x 3 batches


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("train-kill")
    proc = subprocess.run(
        [sys.executable, str(Path(__file__).with_name("train_driver.py")), str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, json.loads(proc.stdout.strip().splitlines()[-1])


def _steps(out: Path, name: str) -> list[int]:
    return [int(line) for line in (out / f"{name}.steps").read_text().split()]


def _assert_same_weights(out: Path, name: str) -> None:
    full, resumed = load_file(str(out / "full.safetensors")), load_file(str(out / f"{name}.safetensors"))
    assert full.keys() == resumed.keys()
    for key in full:
        assert torch.equal(full[key], resumed[key]), key


@pytest.mark.parametrize(
    "killed,resumed,checkpoint_step",
    [("mid", "mid-resume", 4), ("ckpt", "ckpt-resume", 2)],
    ids=["mid-epoch", "in-checkpoint-write"],
)
def test_sigkill_then_resume_equals_the_uninterrupted_run(runs, killed, resumed, checkpoint_step):
    """Pass: the run died by SIGKILL (after step 5, mid-epoch; or inside the step-4 checkpoint
    write, leaving the step-2 checkpoint); the resumed process starts at the step after the
    checkpoint and runs to the end, so the optimizer steps kept (killed run up to the checkpoint,
    then the resumed run) are 1..9 each exactly once; the final weights are bitwise those of the
    uninterrupted run on the CPU."""
    out, status = runs
    assert status["full"] == 0 and status[resumed] == 0
    assert status[killed] == -signal.SIGKILL
    assert _steps(out, "full") == list(range(1, TOTAL_STEPS + 1))
    before = [s for s in _steps(out, killed) if s <= checkpoint_step]
    after = _steps(out, resumed)
    assert after[0] == checkpoint_step + 1
    assert before + after == list(range(1, TOTAL_STEPS + 1))
    _assert_same_weights(out, resumed)
    assert load_checkpoint(out / f"{killed}.pt")["finished"]


STATS = NormStats(x_mean=25.0, y_mean=15.0, pos_std=15.0, v_std=0.5, omega_std=0.15)


def _objective():
    torch.manual_seed(0)
    return ForecastObjective(PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8), STATS), LossWeights())


def _finite_checkpoints(folder: Path) -> list[int]:
    steps = []
    for path in folder.glob("*.pt"):
        state = load_checkpoint(path)
        assert all(torch.isfinite(t).all() for t in state["model"].values() if torch.is_floating_point(t)), path
        steps.append(state["step"])
    return steps


def test_nan_window_stops_the_stage_at_its_step(tmp_path):
    """Pass: a window holding NaN stops training with NonFiniteError at the first step whose batch
    holds it (no later step runs); the weights stay finite and every checkpoint on disk is finite."""
    poses, controls = fleet(8, 2, 6, seed=1)
    poses[5, 1, 3, 0] = float("nan")
    source = TensorSource(poses, controls, batch_size=2, seed=0, shuffle=False)  # window 5 is in batch 2
    objective = _objective()
    with pytest.raises(NonFiniteError, match="step 2 "):
        train_loop(
            objective,
            source,
            LoopSettings(lr=1e-3, lr_min=0.0, epochs=3, eval_every=1),
            checkpoint_path=tmp_path / "c.pt",
        )
    assert all(torch.isfinite(p).all() for p in objective.parameters())
    assert _finite_checkpoints(tmp_path) == [2]


def test_exploding_learning_rate_stops_within_one_step(tmp_path):
    """Pass: with lr = 1e30 the first optimizer step blows the weights up to about 1e30 (still
    finite, so the step-1 checkpoint is written); the next forward pass is non-finite and training
    stops there with NonFiniteError at step 1 (epoch 0, batch 1), naming that checkpoint; only the
    first step was logged, and the one checkpoint on disk is that finite step-1 one."""
    poses, controls = fleet(8, 2, 6, seed=1)
    objective, logger = _objective(), MemoryLogger()
    with pytest.raises(NonFiniteError, match=r"^step 1 \(epoch 0, batch 1\): non-finite loss") as stop:
        train_loop(
            objective,
            TensorSource(poses, controls, batch_size=2, seed=0),
            LoopSettings(lr=1e30, lr_min=0.0, epochs=3, eval_every=1),
            checkpoint_path=tmp_path / "c.pt",
            logger=logger,
            log_every=1,
        )
    assert str(stop.value).endswith("the last checkpoint is from step 1")
    assert [step for step, _ in logger.series("loss")] == [1]
    assert max(float(p.detach().abs().max()) for p in objective.parameters()) > 1e20
    assert _finite_checkpoints(tmp_path) == [1]
