"""What machine a figure was measured on: CPU model and flags, cores, torch version, threads, accelerator.

The CPU's model, flags and native bf16 support come from :mod:`pincode.cpu` (re-exported here for
the benches); a bench never times an emulated bf16 path and says why instead.
"""

from __future__ import annotations

import os
import platform

import torch

from pincode.cpu import BF16_FLAGS, CPUINFO, Bf16Support, bf16_support, cpu_flags, cpu_model

__all__ = [
    "BF16_FLAGS",
    "CPUINFO",
    "REPORTED_FLAGS",
    "Bf16Support",
    "bf16_support",
    "cpu_flags",
    "cpu_model",
    "machine_info",
    "usable_cores",
]

REPORTED_FLAGS = (
    "avx2",
    "fma",
    "avx512f",
    "avx512_bf16",
    "avx512_vnni",
    "avx_vnni",
    "amx_tile",
    "amx_bf16",
    "amx_int8",
)
"""The SIMD flags quoted beside a figure (what decides the matmul peak of each precision)."""


def usable_cores() -> int:
    """Cores this process may run on (the affinity mask, not the host's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def machine_info() -> dict:
    """The ``machine`` object of the benchmark JSON (docs/benchmarks.md) plus a few extras.

    Extras: ``cpu_flags`` (which of :data:`REPORTED_FLAGS` the CPU has; None where unreadable) and
    ``bf16`` (:meth:`Bf16Support.to_dict`).
    """
    flags = cpu_flags()
    info = {
        "cpu": cpu_model(),
        "cores": usable_cores(),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "python": platform.python_version(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
        "cpu_flags": None if flags is None else [f for f in REPORTED_FLAGS if f in flags],
        "bf16": bf16_support(flags).to_dict(),
    }
    return info
