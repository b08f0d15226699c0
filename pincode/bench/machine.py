"""What machine a figure was measured on: CPU model and flags, cores, torch version, threads, accelerator.

The CPU's model, flags and native bf16 support come from :mod:`pincode.core.cpu` (re-exported here for
the benches); a bench never times an emulated bf16 path and says why instead.

The kernels torch runs can be held below what the CPU has: :data:`AVX2_EMULATION` (set before torch
is imported, ``pincode bench ... --isa avx2`` runs itself again in a child process with them)
makes ATen, oneDNN and MKL use their AVX2 kernels on an AVX-512 CPU, an approximation of an
AVX2-only CPU. :func:`cpu_kind` names what a figure ran on (``"AVX-512"``, ``"AVX2"``, ``"AVX2
(emulated on AVX-512)"``), the key the benchmark history groups its rows by.
"""

from __future__ import annotations

import os
import platform

import torch

from pincode.core import cpu
from pincode.core.cpu import BF16_FLAGS, CPUINFO, Bf16Support, cpu_flags, cpu_model, usable_cores

__all__ = [
    "BF16_FLAGS",
    "CPUINFO",
    "REPORTED_FLAGS",
    "Bf16Support",
    "AVX2_EMULATION",
    "bf16_support",
    "cpu_capability",
    "cpu_flags",
    "cpu_kind",
    "isa_emulation",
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


AVX2_EMULATION = {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "AVX2"}
"""The environment that holds torch's CPU kernels to AVX2 (read when torch is imported: a child process's)."""


def isa_emulation() -> dict[str, str]:
    """The variables of :data:`AVX2_EMULATION` set in this process's environment (empty: the CPU's own kernels)."""
    return {name: os.environ[name] for name in AVX2_EMULATION if name in os.environ}


def cpu_capability() -> str:
    """The SIMD level ATen dispatches to (``"AVX512"``, ``"AVX2"``, ``"DEFAULT"``; after ``ATEN_CPU_CAPABILITY``)."""
    return str(torch.backends.cpu.get_cpu_capability())


def cpu_kind(flags: frozenset[str] | None = None, capability: str | None = None) -> str:
    """What a figure ran on: ``"AVX-512"``, ``"AVX2"``, ``"AVX2 (emulated on AVX-512)"``, or the capability."""
    flags = cpu_flags() if flags is None else flags
    capability = cpu_capability() if capability is None else capability
    has_512 = flags is not None and "avx512f" in flags
    if capability == "AVX512":
        return "AVX-512"
    if capability == "AVX2":
        return "AVX2 (emulated on AVX-512)" if has_512 else "AVX2"
    return capability


def bf16_support(flags: frozenset[str] | set[str] | None = None) -> Bf16Support:
    """:func:`pincode.core.cpu.bf16_support`, and unsupported while oneDNN is held to AVX2 (:data:`AVX2_EMULATION`):
    the CPU's bf16 instructions are then out of oneDNN's reach and bf16 would run emulated."""
    support = cpu.bf16_support(flags)
    held = os.environ.get("ONEDNN_MAX_CPU_ISA", "").upper()
    if support.native and held.startswith("AVX2"):
        return Bf16Support(False, (), f"unsupported with the AVX2 kernels (ONEDNN_MAX_CPU_ISA={held})")
    return support


def machine_info() -> dict:
    """The ``machine`` object of the benchmark JSON (docs/benchmarks.md) plus a few extras.

    Extras: ``cpu_flags`` (which of :data:`REPORTED_FLAGS` the CPU has; None where unreadable),
    ``bf16`` (:meth:`Bf16Support.to_dict`), ``cpu_capability`` (ATen's), ``cpu_kind``
    (:func:`cpu_kind`) and ``isa_emulation`` (:func:`isa_emulation`, None when not emulated).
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
        "cpu_capability": cpu_capability(),
        "cpu_kind": cpu_kind(flags),
        "isa_emulation": isa_emulation() or None,
    }
    return info
