"""The matmul peak of oneDNN, the other engine behind torch's CPU matmuls, beside MKL's (:mod:`pincode.bench.peak`).

``torch.matmul`` in float32 on the CPU runs MKL's sgemm. On an AMD EPYC MKL picks its AVX2 kernels
even where the CPU has AVX-512, while oneDNN (``mkldnn::_linear_pointwise``, which the library's
inference field uses, :mod:`pincode.model.packed_mlp`) runs AVX-512: measured 99 against 34 GFLOP/s
on one thread of the same CPU (docs/benchmarks.md). A matmul-bound limit taken from MKL alone would
then sit below what the machine does, so the inference bench takes the best of both engines.
"""

from __future__ import annotations

import time

import torch


def onednn_matmul_flops_per_s(n: int = 2048, repeats: int = 5) -> float | None:
    """Best FLOP/s of an ``n x n`` float32 matmul through oneDNN (packed weight), or None without oneDNN."""
    if not torch.backends.mkldnn.is_available():
        return None
    a = torch.randn(n, n)
    weight = torch.ops.mkldnn._reorder_linear_weight(torch.randn(n, n), n)
    zero = torch.zeros(n)

    def run() -> torch.Tensor:
        return torch.ops.mkldnn._linear_pointwise(a, weight, zero, "none", [], "")

    run()  # warm-up: the primitive, the thread pool, caches
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return 2.0 * n**3 / best
