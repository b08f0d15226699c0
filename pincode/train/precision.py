"""Whether the asked-for training precision runs natively where the stage trains.

bf16 autocast on a CPU without native bf16 (no ``amx_bf16`` / ``avx512_bf16`` flag) is emulated
through fp32 conversions and runs many times *slower* than fp32 (a bf16 matmul at about 1 GFLOP/s
against 126 for fp32 on an AVX2-only AMD EPYC, :mod:`pincode.core.cpu`), so a stage refuses it
up front instead of training for hours at a fraction of the speed. GPUs are not checked here.
"""

from __future__ import annotations

from pincode.core.cpu import bf16_support
from pincode.core.errors import ConfigError


def require_native_precision(precision: str, device: str) -> None:
    """ConfigError when ``precision`` is ``bf16`` on a CPU ``device`` without native bf16."""
    if precision != "bf16" or not device.startswith("cpu"):
        return
    support = bf16_support()
    if not support.native:
        raise ConfigError(
            f"[train] precision = 'bf16' on a CPU whose bf16 is {support.reason}: autocast would emulate "
            "it through fp32, many times slower than fp32 (docs/training.md); use precision = 'fp32' "
            "(--precision fp32), or train where the CPU has amx_bf16 or avx512_bf16, or on a GPU"
        )
