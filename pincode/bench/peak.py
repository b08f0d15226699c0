"""This machine's measured matmul peak, the yardstick for achieved FLOP/s.

A square ``n x n @ n x n`` matmul costs ``2 n^3`` FLOPs. The peak is the best rate over repeats
after a warm-up, in fp32 or bf16. On the CPU a bf16 peak means something only where the CPU has
native bf16 (AMX or AVX512-BF16, :func:`pincode.bench.machine.bf16_support`): elsewhere bf16 is
emulated, the probe measures the emulation (about 1 GFLOP/s on an AVX2 CPU) and any "fraction of
peak" against it is meaningless (a model's mixed bf16/fp32 kernels then reach 50x that "peak").
So the probe refuses bf16 on such a CPU instead of returning a number.
"""

from __future__ import annotations

import time

import torch

from pincode.bench.machine import bf16_support


def matmul_flops_per_s(
    n: int = 2048, dtype: torch.dtype = torch.float32, repeats: int = 5, device: str = "cpu"
) -> float:
    """Best achieved FLOP/s of an ``n x n`` matmul in ``dtype`` over ``repeats`` timed runs.

    Raises:
        ValueError: ``dtype`` is bf16 on a CPU without native bf16 (the probe would time an emulation).
    """
    if dtype is torch.bfloat16 and device == "cpu":
        support = bf16_support()
        if not support.native:
            raise ValueError(f"bf16 matmul peak: {support.reason}; not measured")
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
