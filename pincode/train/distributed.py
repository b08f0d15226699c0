"""Data-parallel training through ``torchrun``: the same script on 1 or N processes.

``torchrun --nproc_per_node 2 -m pincode train cde ...`` sets ``WORLD_SIZE``/``RANK``/``LOCAL_RANK``;
:func:`init_distributed` then joins the process group (``gloo`` on the CPU, ``nccl`` on GPUs).
Every process reads the same global batch and keeps its own slice (:func:`shard`), so the sampler
position is the same everywhere and the averaged gradient equals the single-process one.
"""

from __future__ import annotations

import atexit
import gc
import os
from dataclasses import dataclass

import torch
import torch.distributed as dist

from pincode.data.batch import WindowBatch


@dataclass(frozen=True)
class DistInfo:
    """Where this process stands: ``rank`` of ``world`` processes, and its device."""

    rank: int = 0
    world: int = 1
    device: str = "cpu"

    @property
    def is_main(self) -> bool:
        """Rank 0 logs, evaluates and writes checkpoints."""
        return self.rank == 0


def init_distributed() -> DistInfo:
    """Join the ``torchrun`` process group when ``WORLD_SIZE > 1`` (once); else a single process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistInfo(device="cuda" if torch.cuda.is_available() else "cpu")
    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    cuda = torch.cuda.is_available()
    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if cuda else "gloo")
        atexit.register(_leave_group)
    if cuda:
        torch.cuda.set_device(local)
    return DistInfo(rank=rank, world=world, device=f"cuda:{local}" if cuda else "cpu")


def _leave_group() -> None:
    """At exit: free what holds the process group, then destroy it, before the interpreter tears down.

    Left to the teardown (a DDP wrapper in a reference cycle keeps the gloo group alive until then),
    gloo's threads sometimes outlived their owner and aborted a rank after its work was done
    ("terminate called without an active exception", SIGABRT): 3 of 36 torchrun runs of the DDP
    bench child on the AVX-512 AMD EPYC of 2026-12-24, 0 of 60 with this handler."""
    gc.collect()  # a DDP wrapper left in a reference cycle holds the group: free it first
    if dist.is_initialized():
        dist.destroy_process_group()
    gc.collect()


def shard(batch: WindowBatch, info: DistInfo) -> WindowBatch:
    """This process's contiguous slice of a global batch (``batch.poses.shape[0] >= world``)."""
    if info.world == 1:
        return batch
    n = batch.poses.shape[0]
    lo, hi = info.rank * n // info.world, (info.rank + 1) * n // info.world
    return batch.windows(slice(lo, hi))


def all_true(flag: bool, info: DistInfo) -> bool:
    """Whether ``flag`` holds on every process (one tiny all-reduce)."""
    if info.world == 1:
        return flag
    value = torch.tensor([1 if flag else 0], dtype=torch.int32, device=info.device)
    dist.all_reduce(value, op=dist.ReduceOp.MIN)
    return bool(value.item())


def barrier(info: DistInfo) -> None:
    """Wait for every process (no-op on one)."""
    if info.world > 1:
        dist.barrier()
