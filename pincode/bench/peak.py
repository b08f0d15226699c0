"""This machine's measured matmul peak, the yardstick for achieved FLOP/s.

A square ``n x n @ n x n`` matmul costs ``2 n^3`` FLOPs. The peak is the best rate over repeats
after a warm-up, in fp32 or under bf16 (on the CPU, bf16 tensors use AMX where the CPU has it).
"""

from __future__ import annotations

import time

import torch


def matmul_flops_per_s(n: int = 2048, dtype: torch.dtype = torch.float32, repeats: int = 5,
                       device: str = "cpu") -> float:
    """Best achieved FLOP/s of an ``n x n`` matmul in ``dtype`` over ``repeats`` timed runs."""
    a = torch.randn(n, n, device=device).to(dtype)
    b = torch.randn(n, n, device=device).to(dtype)
    torch.matmul(a, b)  # warm-up: thread pool, kernels, caches
    best = float("inf")
    for _ in range(repeats):
        if device != "cpu":
            torch.cuda.synchronize()
        start = time.perf_counter()
        torch.matmul(a, b)
        if device != "cpu":
            torch.cuda.synchronize()
        best = min(best, time.perf_counter() - start)
    return 2.0 * n**3 / best
