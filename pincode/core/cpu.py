"""The CPU this process runs on: model name, feature flags, and whether it computes bf16 natively.

bf16 on the CPU is fast only with native instructions: AMX (``amx_bf16``, Sapphire Rapids and later)
or AVX512-BF16 (``avx512_bf16``, Cooper Lake, Zen 4). Without either, oneDNN and torch emulate bf16
through fp32 conversions, and a bf16 matmul runs many times *slower* than fp32 (about 1 GFLOP/s
against 126 on this project's AVX2-only AMD EPYC). :func:`bf16_support` reads the flags so that the
benches never time that path and the trainer refuses it (:mod:`pincode.train.precision`).
"""

from __future__ import annotations

import platform
from dataclasses import dataclass
from pathlib import Path

CPUINFO = Path("/proc/cpuinfo")
BF16_FLAGS = ("amx_bf16", "avx512_bf16")
"""CPU flags (as /proc/cpuinfo names them) of native bf16 arithmetic; one of them is enough."""


def _cpuinfo_text() -> str | None:
    try:
        return CPUINFO.read_text(errors="replace")
    except OSError:
        return None


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else :func:`platform.processor`."""
    for line in (_cpuinfo_text() or "").splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def cpu_flags() -> frozenset[str] | None:
    """The CPU's feature flags from the first ``flags`` line of /proc/cpuinfo; None where it cannot be read."""
    for line in (_cpuinfo_text() or "").splitlines():
        if line.startswith("flags"):
            return frozenset(line.split(":", 1)[1].split())
    return None


@dataclass(frozen=True)
class Bf16Support:
    """Whether this CPU computes bf16 natively, and the evidence."""

    native: bool
    """True when at least one of :data:`BF16_FLAGS` is present."""
    flags: tuple[str, ...]
    """The :data:`BF16_FLAGS` found (empty when none, or when the flags could not be read)."""
    reason: str
    """One line for the JSON and the table: ``"native (amx_bf16)"`` or ``"unsupported on this CPU (...)"``."""

    def to_dict(self) -> dict:
        """JSON-able form: ``{"native", "flags", "needs", "reason"}``."""
        return {"native": self.native, "flags": list(self.flags), "needs": list(BF16_FLAGS), "reason": self.reason}


def bf16_support(flags: frozenset[str] | set[str] | None = None) -> Bf16Support:
    """Native bf16 support from ``flags`` (default: this CPU's, :func:`cpu_flags`).

    Unreadable flags (no /proc/cpuinfo, e.g. not Linux) count as unsupported: a bench then skips
    bf16 rather than risk timing an emulated path.
    """
    if flags is None:
        flags = cpu_flags()
    needs = "/".join(BF16_FLAGS)
    if flags is None:
        return Bf16Support(
            False, (), f"unsupported on this CPU (its flags could not be read from {CPUINFO}; need {needs})"
        )
    found = tuple(f for f in BF16_FLAGS if f in flags)
    if not found:
        return Bf16Support(False, (), f"unsupported on this CPU (no {needs} flag)")
    return Bf16Support(True, found, f"native ({', '.join(found)})")


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one, else the machine's count)."""
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1
