"""The one training loop every trainable forecaster uses (PINCoDE, its autoencoder, the baselines).

``train_loop(objective, source, settings, ...)``: ``objective`` is an ``nn.Module`` whose
``forward(poses, controls, dt_s)`` returns ``{"loss": scalar, <term>: scalar, ...}`` (see
:mod:`pincode.train.objectives`); only parameters with ``requires_grad`` are optimised. Each
iteration runs visible phases, nanoGPT-style:

1. lr: the cosine schedule (Adam, ``lr`` -> ``lr_min`` over the run's steps);
2. eval & checkpoint: every ``eval_every`` steps (rank 0), then ``stop_when(eval)`` may end the run;
3. forward / backward: on this process's shard of the global batch (autocast bf16 if asked);
4. clip: global gradient norm; a non-finite loss or gradient stops with :class:`NonFiniteError`
   before any weight changes;
5. step: optimizer and scheduler;
6. log: loss terms, lr, gradient norm, windows/s to the logger and the progress line.

Resuming reads the checkpoint (model, optimizer, scheduler, RNG, step, sampler position) and
continues exactly: on the CPU the result is bitwise the one of an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel

from pincode.core.progress import Progress
from pincode.model.history import history_kwargs, reads_plan_context
from pincode.train.checkpoint import NonFiniteError, load_checkpoint, save_checkpoint
from pincode.train.config import LoopSettings
from pincode.train.data import BatchSource
from pincode.train.distributed import DistInfo, all_true, barrier, shard
from pincode.train.logger import Logger, NullLogger

Evaluate = Callable[[nn.Module], dict[str, float]]
"""Scores the objective on held-out data: ``evaluate(objective) -> {metric: value}``."""


@dataclass
class LoopResult:
    """What a run of the loop did."""

    steps: int
    """Optimisation steps done in total (including those before a resume)."""
    stopped_early: bool
    """``stop_when`` ended the run before the step budget."""
    last_losses: dict[str, float] = field(default_factory=dict)
    """Loss terms of the last step."""
    last_eval: dict[str, float] = field(default_factory=dict)
    """Metrics of the last evaluation."""
    windows: int = 0
    """Windows trained on in this process's session (global batch sizes summed)."""
    seconds: float = 0.0
    """Wall time of the forward/backward/step phases in this session [s]."""

    @property
    def windows_per_s(self) -> float:
        """Training throughput of this session (global windows per second of step time)."""
        return self.windows / self.seconds if self.seconds > 0 else 0.0


def total_steps(settings: LoopSettings, source: BatchSource) -> int:
    """Steps the run will take: epochs x batches, capped by ``max_steps`` when set."""
    steps = settings.epochs * max(source.batches_per_epoch(), 1)
    return min(steps, settings.max_steps) if settings.max_steps else steps


def _state(
    objective: nn.Module,
    optimizer,
    scheduler,
    step: int,
    epoch: int,
    batch: int,
    finished: bool,
    last_eval: dict[str, float],
    settings: LoopSettings,
) -> dict:
    return {
        "model": objective.state_dict(),
        "optimizer": optimizer.state_dict(),
        "scheduler": scheduler.state_dict(),
        "step": step,
        "epoch": epoch,
        "batch": batch,
        "finished": finished,
        "rng": torch.get_rng_state(),
        "last_eval": dict(last_eval),
        "settings": dataclasses.asdict(settings),
    }


def train_loop(
    objective: nn.Module,
    source: BatchSource,
    settings: LoopSettings,
    *,
    checkpoint_path: str | Path | None = None,
    logger: Logger | None = None,
    evaluate: Evaluate | None = None,
    stop_when: Callable[[dict[str, float]], bool] | None = None,
    resume: bool = False,
    progress: Progress | None = None,
    dist_info: DistInfo | None = None,
    log_every: int = 10,
) -> LoopResult:
    """Train ``objective`` on ``source``; returns a :class:`LoopResult`.

    Args:
        objective: module whose forward ``(poses, controls, dt_s)`` returns a dict with ``"loss"``.
        source: the training batches (global batches; each process keeps its shard).
        settings: lr schedule, epochs/steps, clipping, precision, eval cadence, seed.
        checkpoint_path: where checkpoints go (None: none are written and resume is impossible).
        logger: receives metrics (rank 0 only).
        evaluate: validation metrics, run on rank 0 at every checkpoint.
        stop_when: called with the evaluation metrics; ``True`` ends the run (e.g. AE target reached).
        resume: continue from ``checkpoint_path`` if it exists (a finished run returns at once).
        progress: a progress line (step, loss terms, windows/s, ETA).
        dist_info: the process group position (default: one process on the CPU).
        log_every: log metrics every this many steps.

    Raises:
        NonFiniteError: a loss or gradient was NaN/inf (no checkpoint with such weights is written).
    """
    info = dist_info or DistInfo()
    logger = logger or NullLogger()
    ckpt = Path(checkpoint_path) if checkpoint_path is not None else None
    torch.manual_seed(settings.seed)
    params = [p for p in objective.parameters() if p.requires_grad]
    if not params:
        raise ValueError("train_loop: the objective has no trainable parameter")
    optimizer = torch.optim.Adam(params, lr=settings.lr)
    steps_total = total_steps(settings, source)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimizer, T_max=max(steps_total, 1), eta_min=settings.lr_min
    )
    step, epoch, batch_index, last_eval, finished = 0, 0, 0, {}, False
    if resume and ckpt is not None and ckpt.exists():
        state = load_checkpoint(ckpt)
        objective.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        step, epoch, batch_index = int(state["step"]), int(state["epoch"]), int(state["batch"])
        finished, last_eval = bool(state["finished"]), dict(state["last_eval"])
        torch.set_rng_state(state["rng"])
    result = LoopResult(steps=step, stopped_early=finished and step < steps_total, last_eval=last_eval)
    if progress is not None:
        progress.done = step  # a resumed run counts from where it stopped
    if finished:
        return result
    evaluated_at = step if resume and step > 0 else -1  # the checkpoint we resumed from holds that evaluation
    model = DistributedDataParallel(objective) if info.world > 1 else objective
    autocast = settings.precision == "bf16"
    device_type = "cuda" if info.device.startswith("cuda") else "cpu"

    def checkpoint(done: bool) -> None:
        if ckpt is not None and info.is_main:
            save_checkpoint(
                ckpt,
                _state(objective, optimizer, scheduler, step, epoch, batch_index, done, last_eval, settings),
                objective,
            )
        barrier(info)

    def eval_and_checkpoint(done: bool) -> bool:
        nonlocal last_eval, evaluated_at
        if evaluate is not None and info.is_main:
            objective.eval()
            with torch.no_grad():
                last_eval = {k: float(v) for k, v in evaluate(objective).items()}
            objective.train()
            logger.log_metrics({f"val_{k}": v for k, v in last_eval.items()}, step)
        stop = bool(stop_when(last_eval)) if stop_when is not None and last_eval else False
        stop = not all_true(not stop, info) if info.world > 1 else stop
        evaluated_at = step
        checkpoint(done or stop)
        return stop

    # the batches' plan context goes to an objective whose model reads it (the autoencoder objective ignores it)
    plan_context = reads_plan_context(getattr(objective, "model", None))
    objective.train()
    while step < steps_total:
        seen = 0
        for batch in source.epoch(epoch, batch_index):
            seen += 1
            if step >= steps_total:
                break
            # 1. lr: set by the scheduler (stepped after each optimizer step)
            lr = optimizer.param_groups[0]["lr"]
            # 2. eval & checkpoint
            # (a run with a target is also checked before its first step: it may be met already)
            if step != evaluated_at and (step % settings.eval_every == 0) and (step > 0 or stop_when is not None):
                if eval_and_checkpoint(False):
                    result.stopped_early = True
                    result.steps, result.last_eval = step, last_eval
                    return result
            if batch.poses.shape[0] < info.world:
                batch_index += 1
                continue
            # 3. forward / backward
            started = time.perf_counter()
            local = shard(batch, info).to(info.device)
            with torch.autocast(device_type, dtype=torch.bfloat16, enabled=autocast):
                terms = model(local.poses, local.controls, local.dt_s, **history_kwargs(local, plan_context))
            loss = terms["loss"].float()
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            # 4. clip (and the non-finite guard, agreed by every process)
            grad_norm = torch.nn.utils.clip_grad_norm_(params, settings.clip_norm)
            finite = bool(torch.isfinite(loss)) and bool(torch.isfinite(grad_norm))
            if not all_true(finite, info):
                values = ", ".join(f"{k}={float(v.detach()):.4g}" for k, v in terms.items())
                raise NonFiniteError(
                    f"step {step} (epoch {epoch}, batch {batch_index}): non-finite loss or "
                    f"gradient ({values}, grad_norm={float(grad_norm):.4g}); stopped, the last "
                    f"checkpoint is from step {evaluated_at if evaluated_at >= 0 else 'none'}"
                )
            # 5. step
            optimizer.step()
            scheduler.step()
            step += 1
            batch_index += 1
            elapsed = time.perf_counter() - started
            result.windows += batch.poses.shape[0]
            result.seconds += elapsed
            # 6. log
            result.last_losses = {k: float(v.detach()) for k, v in terms.items()}
            if info.is_main:
                rate = batch.poses.shape[0] / max(elapsed, 1e-9)
                if step % log_every == 0 or step == steps_total:
                    logger.log_metrics(
                        {**result.last_losses, "lr": lr, "grad_norm": float(grad_norm), "windows_per_s": rate}, step
                    )
                if progress is not None:
                    note = " ".join(f"{k}={v:.4g}" for k, v in result.last_losses.items())
                    progress.update(1, f"{note} {result.windows_per_s:.1f} win/s")
        else:
            if seen == 0 and batch_index == 0:
                raise ValueError(f"train_loop: the batch source yielded no batch in epoch {epoch}")
            epoch, batch_index = epoch + 1, 0
            continue
        break
    eval_and_checkpoint(True)
    result.steps, result.last_eval = step, last_eval
    if progress is not None and info.is_main:
        progress.close(" ".join(f"{k}={v:.4g}" for k, v in result.last_losses.items()))
    return result
