"""Normalisation statistics of a dataset, computed on the train split only (:class:`pincode.core.stats.NormStats`)."""

from __future__ import annotations

import numpy as np

from pincode.core.frame import SUMS, orientation_from_sums, orientation_sums
from pincode.core.stats import NormStats

MIN_STD = 1e-6
"""Floor on a spread (a fleet that never turns must not give omega_std = 0)."""


def stats_from_rows(series: np.ndarray, chunk_rows: int = 1 << 20) -> NormStats:
    """:class:`NormStats` of ``series (rows, 5)`` (x, y, theta, v, omega), read in chunks (memmap-friendly);
    ``phi`` is the site's orientation (:mod:`pincode.core.frame`) of the same rows."""
    n = series.shape[0]
    if n == 0:
        raise ValueError("no train samples to compute normalisation statistics from")
    s1 = np.zeros(5)
    s2 = np.zeros(5)
    turns = np.zeros(SUMS)
    for a in range(0, n, chunk_rows):
        block = np.asarray(series[a : a + chunk_rows], dtype=np.float64)
        s1 += block.sum(axis=0)
        s2 += (block * block).sum(axis=0)
        turns += orientation_sums(block[:, 2], block[:, 3])
    mean = s1 / n
    var = np.maximum(s2 / n - mean * mean, 0.0)
    return NormStats(
        x_mean=float(mean[0]),
        y_mean=float(mean[1]),
        pos_std=float(max(np.sqrt((var[0] + var[1]) / 2.0), MIN_STD)),
        v_std=float(max(np.sqrt(var[3]), MIN_STD)),
        omega_std=float(max(np.sqrt(var[4]), MIN_STD)),
        phi=orientation_from_sums(turns),
    )
