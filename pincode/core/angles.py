"""Headings: one wrapping formula for Python floats, numpy arrays and torch tensors."""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np

TWO_PI = 2.0 * math.pi

Angle = TypeVar("Angle")


def wrap_angle(angle: Angle) -> Angle:
    """Angles [rad] wrapped to ``(-pi, pi]``, elementwise: ``pi`` stays ``pi``, ``-pi`` becomes ``pi``.

    ``pi - ((pi - angle) mod 2 pi)`` with the floored modulo (Python's ``%``: ``numpy.mod`` on
    arrays, ``torch.remainder`` on tensors), so the same expression serves every array type, keeps
    the input's dtype and device, and is differentiable with slope 1 almost everywhere. NaN and inf
    stay NaN without a numpy warning (the lake's row rules quarantine them).

    Args:
        angle: radians, any shape (float, ``numpy.ndarray``, ``pandas.Series`` or ``torch.Tensor``).

    Returns:
        the wrapped angles, same type and shape.
    """
    with np.errstate(invalid="ignore"):
        return math.pi - (math.pi - angle) % TWO_PI  # type: ignore[operator, return-value]
