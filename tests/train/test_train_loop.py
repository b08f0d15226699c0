"""The training loop: bitwise resume after a kill, the non-finite guard, bf16, logging."""

import math

import pytest
import torch
from torch import nn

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

STATS = NormStats(x_mean=25.0, y_mean=15.0, pos_std=15.0, v_std=0.5, omega_std=0.15)


def make_objective(seed=0):
    torch.manual_seed(seed)
    model = PINCoDE(
        ModelConfig(
            ae_hidden=8, field_hidden=16, ae_layers=3, field_hidden_layers=2, interaction=True, interaction_features=4
        ),
        STATS,
    )
    return ForecastObjective(model, LossWeights())


def source():
    poses, controls = fleet(12, 3, 8, seed=1)
    return TensorSource(poses, controls, batch_size=4, seed=7)  # 3 batches per epoch


SETTINGS = LoopSettings(lr=3e-3, lr_min=1e-4, epochs=3, eval_every=2, seed=5)


class Kill(Exception):
    pass


class KillAt(MemoryLogger):
    """Raises (like a SIGKILL between two steps) once metrics of step ``at`` are logged."""

    def __init__(self, at):
        super().__init__()
        self.at = at

    def log_metrics(self, metrics, step):
        super().log_metrics(metrics, step)
        if step == self.at:
            raise Kill


def evaluate(objective):
    batch = next(iter(source().epoch(0)))
    return {"loss": float(objective(batch.poses, batch.controls, 1.0)["loss"])}


def test_resume_after_a_kill_is_bitwise_the_uninterrupted_run(tmp_path):
    full = make_objective()
    train_loop(full, source(), SETTINGS, checkpoint_path=tmp_path / "full.pt", evaluate=None, log_every=1)

    killed = make_objective()
    with pytest.raises(Kill):  # killed after step 5; the last checkpoint is from step 4 (epoch 1, batch 1)
        train_loop(killed, source(), SETTINGS, checkpoint_path=tmp_path / "run.pt", logger=KillAt(5), log_every=1)
    state = load_checkpoint(tmp_path / "run.pt")
    assert (state["step"], state["epoch"], state["batch"], state["finished"]) == (4, 1, 1, False)

    resumed = make_objective(seed=123)  # different init: everything must come from the checkpoint
    result = train_loop(resumed, source(), SETTINGS, checkpoint_path=tmp_path / "run.pt", resume=True, log_every=1)
    assert result.steps == 9
    for (name, a), (_, b) in zip(full.state_dict().items(), resumed.state_dict().items()):
        assert torch.equal(a, b), name
    assert load_checkpoint(tmp_path / "run.pt")["finished"]
    # a finished run resumes to nothing
    again = train_loop(make_objective(), source(), SETTINGS, checkpoint_path=tmp_path / "run.pt", resume=True)
    assert again.steps == 9 and again.windows == 0


class Explodes(nn.Module):
    """A loss that becomes NaN at a given step."""

    def __init__(self, at):
        super().__init__()
        self.w = nn.Parameter(torch.ones(3))
        self.calls, self.at = 0, at

    def forward(self, poses, controls, dt_s):
        self.calls += 1
        loss = (self.w * poses[:, 0, 1]).pow(2).mean()
        if self.calls > self.at:
            loss = loss * float("nan")
        return {"loss": loss}


def test_non_finite_loss_stops_with_a_clear_error_and_no_bad_checkpoint(tmp_path):
    objective = Explodes(at=3)
    with pytest.raises(NonFiniteError, match=r"step 3 .*non-finite loss"):
        train_loop(objective, source(), LoopSettings(epochs=5, eval_every=2), checkpoint_path=tmp_path / "c.pt")
    assert torch.isfinite(objective.w).all()  # the bad step never reached the weights
    state = load_checkpoint(tmp_path / "c.pt")
    assert state["step"] == 2 and torch.isfinite(state["model"]["w"]).all()


def test_bf16_trains_and_logs_every_term(tmp_path):
    logger = MemoryLogger()
    objective = make_objective()
    initial = {k: v.clone() for k, v in objective.state_dict().items()}
    result = train_loop(
        objective,
        source(),
        LoopSettings(epochs=1, eval_every=2, precision="bf16"),
        logger=logger,
        evaluate=evaluate,
        log_every=1,
        checkpoint_path=tmp_path / "c.pt",
    )
    assert result.steps == 3 and result.windows == 12 and result.windows_per_s > 0
    assert {"loss", "pred", "uni", "acc", "lr", "grad_norm", "windows_per_s"} <= set(logger.metrics[0][1])
    assert [s for s, m in logger.metrics if "val_loss" in m] == [2, 3]
    trained = objective.state_dict()
    assert all(torch.isfinite(v).all() for v in trained.values())  # the trained weights, not a fresh model's
    assert [k for k, v in trained.items() if torch.equal(v, initial[k])] == []  # the bf16 steps moved every weight
    assert all(math.isfinite(m["loss"]) for _, m in logger.metrics if "loss" in m)


def test_stop_when_ends_the_run_and_is_remembered(tmp_path):
    calls = []
    result = train_loop(
        make_objective(),
        source(),
        LoopSettings(epochs=3, eval_every=2),
        evaluate=evaluate,
        stop_when=lambda m: calls.append(m) or len(calls) == 2,
        checkpoint_path=tmp_path / "c.pt",
    )
    assert result.stopped_early and result.steps == 2 and len(calls) == 2  # checked before step 0 and at step 2
    again = train_loop(
        make_objective(), source(), LoopSettings(epochs=3, eval_every=2), checkpoint_path=tmp_path / "c.pt", resume=True
    )
    assert again.steps == 2 and again.stopped_early
