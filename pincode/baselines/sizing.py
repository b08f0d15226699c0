"""Parameter counts, and widths chosen so that a baseline's parameter count matches a target.

The paper matches each discrete-time baseline to the CDE's active parameters (1.1 M there); here
the target is every parameter PINCoDE's CDE stage trains (its vector field and its history encoder:
:func:`pincode.train.baselines.cde_active_parameters`) and the count every trainable parameter of the
baseline (a ``*_full`` baseline's own history encoder included, so its network is the narrower);
:func:`match_width` finds the width whose count is closest to the target (counts grow
monotonically with width; candidate models are built on the ``meta`` device, so no memory is
allocated). The transformer's ``d_model`` must be a multiple of its heads, which is coarse, so its
feed-forward width is then tuned to close the gap.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import torch
from torch import nn

from pincode.baselines.registry import build_learned
from pincode.baselines.spec import NetSpec
from pincode.core.errors import ConfigError


def count_parameters(module: nn.Module, trainable_only: bool = True) -> int:
    """Number of (trainable) scalar parameters of ``module``."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad or not trainable_only)


def spec_parameters(spec: NetSpec) -> int:
    """Trainable parameters of the baseline ``spec`` describes (built on the meta device)."""
    with torch.device("meta"):
        return count_parameters(build_learned(spec))


def _closest(count: Callable[[int], int], target: int, limit: int) -> int:
    """The integer ``u`` in ``[1, limit]`` with ``count(u)`` closest to ``target`` (``count`` non-decreasing)."""
    hi = 1
    while count(hi) < target and hi < limit:
        hi = min(2 * hi, limit)
    lo = max(1, hi // 2)
    while lo < hi:  # smallest u with count(u) >= target
        mid = (lo + hi) // 2
        if count(mid) >= target:
            hi = mid
        else:
            lo = mid + 1
    return min((u for u in (lo - 1, lo) if u >= 1), key=lambda u: abs(count(u) - target))


def match_width(spec: NetSpec, target: int, tolerance: float = 0.05, max_width: int = 16384) -> NetSpec:
    """``spec`` with the width (and, for the transformer, feed-forward width) closest to ``target`` parameters.

    Raises :class:`ConfigError` when the closest count misses the target by more than ``tolerance``.
    """
    if target <= 0:
        raise ConfigError(f"target parameter count must be > 0, got {target}")
    if spec.arch == "transformer":
        step = spec.heads

        def by_width(u: int) -> int:
            return spec_parameters(dataclasses.replace(spec, width=u * step, ff_width=0))

        units = _closest(by_width, target, max_width // step)
        if by_width(units) > target and units > 1:
            units -= 1  # then grow the feed-forward width up to the target
        width = units * step
        ff = _closest(lambda f: spec_parameters(dataclasses.replace(spec, width=width, ff_width=f)), target, 64 * width)
        best = dataclasses.replace(spec, width=width, ff_width=ff)
    else:
        width = _closest(lambda u: spec_parameters(dataclasses.replace(spec, width=u)), target, max_width)
        best = dataclasses.replace(spec, width=width)
    n = spec_parameters(best)
    if abs(n - target) > tolerance * target:
        raise ConfigError(
            f"{spec.name}: the closest width {best.width} has {n} parameters, more than "
            f"{tolerance:.0%} from the target {target}; change layers or the target"
        )
    return best
