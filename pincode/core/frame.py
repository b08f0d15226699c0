"""The site's orientation ``phi``: the direction of its aisles, estimated from the train split's headings.

A grid site's robots drive along four aisle directions ``phi + k pi / 2``. The map's frame is a
choice of coordinates; ``phi`` is what the models read headings relative to (``theta - phi``), so
that rotating every pose of a lake by ``alpha`` changes ``phi`` by ``alpha`` and the models' inputs
not at all (:class:`~pincode.core.stats.NormStats` stores it beside the means and spreads).

With speed weights ``w = |v|`` (a standing robot's heading says nothing about the aisles; a fast
straight run says most) over the train windows' samples:

- ``phi4 = atan2(sum w sin 4 theta, sum w cos 4 theta) / 4`` in ``(-pi/4, pi/4]``: the aisle
  direction modulo a quarter turn;
- ``psi = atan2(sum w sin theta, sum w cos theta)``: the mean direction of travel;
- ``phi = wrap(phi4 + (pi/2) round(wrap(psi - phi4) / (pi/2)))``: the aisle direction nearest ``psi``.

Why the quarter is resolved: the heading features ``cos, sin (theta - phi)`` turn by a quarter when
``phi`` does (only those of ``4 (theta - phi)`` do not), so a ``phi`` known only modulo ``pi/2`` would
leave the models' first-harmonic inputs frame dependent. Both steps are equivariant: headings
rotated by ``alpha`` give ``phi + alpha`` (mod ``2 pi``) to float rounding, except when ``psi`` falls
exactly on a boundary between two quarters. Sums of zero (no moving sample) give ``phi = 0``.
"""

from __future__ import annotations

import math

import numpy as np

from pincode.core.angles import wrap_angle

SUMS = 4
"""Width of :func:`orientation_sums`: ``(sum w cos theta, sum w sin theta, sum w cos 4theta, sum w sin 4theta)``."""


def orientation_sums(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``(4,)`` float64 speed-weighted sums of ``cos, sin`` of ``theta`` and ``4 theta`` (see the module
    docstring); ``theta`` [rad] and ``v`` [m/s] of the same shape. Rows with a non-finite value are
    left out. Sums of chunks add up to the sums of the whole."""
    theta = np.asarray(theta, dtype=np.float64).ravel()
    w = np.abs(np.asarray(v, dtype=np.float64).ravel())
    ok = np.isfinite(theta) & np.isfinite(w)
    if not ok.all():
        theta, w = theta[ok], w[ok]
    c, s = np.cos(theta), np.sin(theta)
    c2, s2 = c * c - s * s, 2.0 * c * s
    c4, s4 = c2 * c2 - s2 * s2, 2.0 * c2 * s2
    return np.array([w @ c, w @ s, w @ c4, w @ s4], dtype=np.float64)


def orientation_from_sums(sums: np.ndarray) -> float:
    """``phi`` [rad] in ``(-pi, pi]`` from :func:`orientation_sums` (summed over chunks)."""
    c1, s1, c4, s4 = (float(x) for x in sums)
    phi4 = math.atan2(s4, c4) / 4.0
    psi = math.atan2(s1, c1)
    quarter = round(float(wrap_angle(psi - phi4)) / (math.pi / 2.0))
    return float(wrap_angle(phi4 + quarter * (math.pi / 2.0)))


def site_orientation(theta: np.ndarray, v: np.ndarray) -> float:
    """``phi`` [rad] of headings ``theta`` [rad] at speeds ``v`` [m/s] (any equal shapes)."""
    return orientation_from_sums(orientation_sums(theta, v))
