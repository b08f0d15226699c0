"""What the plans known at a forecast's start say about each robot beyond its reference: the plan context.

The reference read from a known plan ends at the plan's last known waypoint; what the robot does after
it depends on what that waypoint is. After a ``fetch`` the robot lifts the pod and carries it to a
station (the carry part is issued only when the lift ends); after a ``return`` it drops the pod and
takes its next task or drives home; after a ``park`` or a ``charge`` it stays. Every waypoint's
``kind`` is known when its part is issued, so a live forecast may read it. Per robot and window start
``t0`` the context is :data:`PLAN_CONTEXT_FEATURES` numbers:

- a one-hot of the ``kind`` of the last known waypoint (the known plan's end, ahead of ``t0`` or
  behind it) over :data:`PLAN_KINDS`;
- ``kind_unknown``: 1 when that waypoint's kind is missing or not one of :data:`PLAN_KINDS` (a plans
  table without a ``kind`` column), or no waypoint is known;
- ``known``: 1 when a waypoint is known within the look-back, else 0 (every other feature is then 0
  but ``kind_unknown``);
- ``end_in``: its planned arrival minus ``t0`` in :data:`END_SCALE_S` units, clipped to
  ``[-END_CLIP, END_CLIP]`` (negative: the robot reached the end of its known plan that long ago).

A robot whose context is not given at all (a request without plans) reads :func:`no_context`: nothing
known.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import torch

from pincode.core.errors import DataError

PLAN_KINDS = ("fetch", "carry", "queue", "dwell", "return", "park", "charge")
"""The waypoint kinds the context tells apart (docs/input-format.md); any other reads as unknown."""
PLAN_CONTEXT_FEATURES = len(PLAN_KINDS) + 3
"""Per-robot features: the kind one-hot, ``kind_unknown``, ``known``, ``end_in``."""
END_SCALE_S = 60.0
"""Unit of ``end_in`` [s]."""
END_CLIP = 5.0
"""``end_in`` is clipped to ``+-END_CLIP`` units (5 min)."""
UNKNOWN_KIND = -1
"""Code of a waypoint whose kind is missing or not in :data:`PLAN_KINDS`."""


def kind_codes(kinds: pd.Series | np.ndarray | None, n: int) -> np.ndarray:
    """``(n,)`` int8 index into :data:`PLAN_KINDS` of each waypoint's ``kind`` (:data:`UNKNOWN_KIND` where
    it is missing or another string); ``kinds`` None (no ``kind`` column): every one unknown."""
    if kinds is None:
        return np.full(n, UNKNOWN_KIND, dtype=np.int8)
    lookup = {k: i for i, k in enumerate(PLAN_KINDS)}
    return np.array([lookup.get(k, UNKNOWN_KIND) if isinstance(k, str) else UNKNOWN_KIND for k in kinds], dtype=np.int8)


def no_context(shape: tuple[int, ...]) -> np.ndarray:
    """``(*shape, PLAN_CONTEXT_FEATURES)`` float32 contexts of robots with no known plan."""
    out = np.zeros((*shape, PLAN_CONTEXT_FEATURES), dtype=np.float32)
    out[..., len(PLAN_KINDS)] = 1.0
    return out


def context_of(kind: int, end_in_s: float) -> np.ndarray:
    """``(PLAN_CONTEXT_FEATURES,)`` float32 context of a robot whose known plan ends at a waypoint of kind
    code ``kind`` (:func:`kind_codes`), ``end_in_s`` [s] after the start (negative: before it)."""
    out = np.zeros(PLAN_CONTEXT_FEATURES, dtype=np.float32)
    if 0 <= kind < len(PLAN_KINDS):
        out[kind] = 1.0
    else:
        out[len(PLAN_KINDS)] = 1.0
    out[len(PLAN_KINDS) + 1] = 1.0
    out[len(PLAN_KINDS) + 2] = float(np.clip(end_in_s / END_SCALE_S, -END_CLIP, END_CLIP))
    return out


def plan_context_tensor(plan_context: torch.Tensor | None, like: torch.Tensor) -> torch.Tensor:
    """``(B, R, PLAN_CONTEXT_FEATURES)`` float32 on ``like``'s device: ``plan_context`` checked, or
    :func:`no_context` for the ``(B, R)`` robots of ``like`` (``(B, R, ...)``, a model's initial poses) when
    None; refuses another shape by name (what a model's ``forecast`` reads)."""
    b, r = like.shape[:2]
    if plan_context is None:
        return torch.from_numpy(no_context((b, r))).to(like.device)
    if tuple(plan_context.shape) != (b, r, PLAN_CONTEXT_FEATURES):
        raise DataError(
            f"plan_context must be (batch, robot, {PLAN_CONTEXT_FEATURES}) = {(b, r, PLAN_CONTEXT_FEATURES)}, "
            f"got {tuple(plan_context.shape)}"
        )
    return plan_context.to(device=like.device, dtype=torch.float32)
