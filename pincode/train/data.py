"""Batch sources the training loop draws from: a dataset split, or tensors in memory (tests, baselines).

A source yields the batches of epoch ``e`` in an order fixed by its seed and ``e``, and can start
an epoch at batch ``k`` (resume): the sampler position is just ``(epoch, batch)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any, Protocol

import torch

from pincode.data.batch import WindowBatch


class BatchSource(Protocol):
    """Deterministic, resumable batches of windows."""

    def batches_per_epoch(self) -> int:
        """Number of batches one epoch yields (at most)."""
        ...

    def epoch(self, epoch: int, start_batch: int = 0) -> Iterator[WindowBatch]:
        """The batches of ``epoch`` from number ``start_batch`` on."""
        ...


class TensorSource:
    """Batches from tensors in memory, shuffled per epoch by ``seed`` (the last partial batch dropped).

    Args:
        poses: ``(N, R, T, 3)`` window poses; controls: ``(N, R, T, 2)``.
        batch_size: windows per batch; seed: shuffling seed; shuffle: ``False`` keeps the order.
        history: ``(N, R, Hh, 5)`` each window's past (for a model with a history encoder), or None.
    """

    def __init__(
        self,
        poses: torch.Tensor,
        controls: torch.Tensor,
        batch_size: int,
        seed: int = 0,
        shuffle: bool = True,
        dt_s: float = 1.0,
        history: torch.Tensor | None = None,
    ) -> None:
        if poses.shape[0] < batch_size:
            raise ValueError(f"TensorSource: {poses.shape[0]} windows are fewer than one batch of {batch_size}")
        if history is not None and history.shape[:2] != poses.shape[:2]:
            raise ValueError(
                f"TensorSource: history {tuple(history.shape)} does not match poses {tuple(poses.shape[:2])}"
            )
        self.poses, self.controls, self.history = poses, controls, history
        self.batch_size, self.seed, self.shuffle, self.dt_s = batch_size, seed, shuffle, dt_s

    def batches_per_epoch(self) -> int:
        return self.poses.shape[0] // self.batch_size

    def epoch(self, epoch: int, start_batch: int = 0) -> Iterator[WindowBatch]:
        n = self.poses.shape[0]
        if self.shuffle:
            order = torch.randperm(n, generator=torch.Generator().manual_seed(self.seed * 1_000_003 + epoch))
        else:
            order = torch.arange(n)
        for k in range(start_batch, self.batches_per_epoch()):
            idx = order[k * self.batch_size : (k + 1) * self.batch_size]
            history = self.history[idx] if self.history is not None else None
            yield WindowBatch(self.poses[idx], self.controls[idx], idx.to(torch.int64), self.dt_s, history)


class DatasetSource:
    """Batches of one split of a dataset (``pincode.data.loader`` ``Dataset``), shuffled by ``seed + epoch``.

    Args:
        dataset: an opened dataset (``.batches``, ``.n_windows``).
        split: ``"train"`` or ``"val"``; horizon_s: prefix length [s]; batch_size: windows per batch.
        history_s: seconds of history each batch carries (0: none; a model with a history encoder).
        inputs: ``logged`` or ``known`` (:data:`pincode.data.loader.INPUTS`).
    """

    def __init__(
        self,
        dataset: Any,
        split: str,
        horizon_s: int,
        batch_size: int,
        seed: int = 0,
        shuffle: bool = True,
        history_s: int = 0,
        inputs: str = "logged",
    ) -> None:
        self.dataset, self.split, self.horizon_s, self.history_s = dataset, split, horizon_s, history_s
        self.inputs = inputs
        self.batch_size, self.seed, self.shuffle = batch_size, seed, shuffle

    @property
    def drop_last(self) -> bool:
        """Drop the partial last batch (constant batch size) unless the split is smaller than a batch."""
        return self.dataset.n_windows(self.split) >= self.batch_size

    def batches_per_epoch(self) -> int:
        n = self.dataset.n_windows(self.split)
        return n // self.batch_size if self.drop_last else math.ceil(n / self.batch_size)

    def epoch(self, epoch: int, start_batch: int = 0) -> Iterator[WindowBatch]:
        return self.dataset.batches(
            self.split,
            self.horizon_s,
            self.batch_size,
            shuffle=self.shuffle,
            seed=self.seed * 1_000_003 + epoch,
            start_batch=start_batch,
            drop_last=self.drop_last,
            **({"history_s": self.history_s} if self.history_s else {}),
            **({"inputs": self.inputs} if self.inputs != "logged" else {}),
        )
