"""The stats a model is trained with: the dataset's, with the site orientation of an older dataset filled in.

A dataset built since the site orientation existed stores ``phi`` in its manifest's stats
(:func:`pincode.data.stats.stats_from_rows`). One built before lacks it (it loads with ``phi = 0``,
the map's frame); :func:`training_stats` then estimates it from the train windows' samples
(:mod:`pincode.core.frame`), one chunked pass over their headings and speeds, so that a model or
learned baseline trained on it does not depend on the map's frame either.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pincode.core.frame import SUMS, orientation_from_sums, orientation_sums
from pincode.core.stats import NormStats

CHUNK_ROWS = 1 << 20
"""Series rows read at a time."""


def train_rows(offsets: np.ndarray, window_s: int) -> np.ndarray:
    """``(K, 2)`` int64 disjoint ``[start, stop)`` series-row ranges covering every train window's
    samples, for ``offsets (n_windows, N)`` (row of each slot's ``t = 0``) and windows of
    ``window_s + 1`` samples; sorted."""
    starts = np.unique(np.asarray(offsets, dtype=np.int64).ravel())
    if starts.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    stops = starts + (window_s + 1)  # sorted as the starts are
    begins = np.concatenate(([True], starts[1:] > stops[:-1]))  # a gap before this window
    first = np.flatnonzero(begins)
    last = np.concatenate((first[1:] - 1, [starts.size - 1]))
    return np.stack((starts[first], stops[last]), axis=-1)


def series_orientation(series: np.ndarray, ranges: np.ndarray) -> float:
    """``phi`` [rad] of the rows ``ranges (K, 2)`` of ``series (rows, 5)`` (x, y, theta, v, omega)."""
    sums = np.zeros(SUMS)
    for a, b in ranges:
        for c in range(int(a), int(b), CHUNK_ROWS):
            block = np.asarray(series[c : min(c + CHUNK_ROWS, int(b))])
            sums += orientation_sums(block[:, 2], block[:, 3])
    return orientation_from_sums(sums)


def training_stats(dataset) -> NormStats:
    """``dataset.stats`` with ``phi`` estimated from the train windows when the manifest has none.

    ``dataset``: an opened :class:`~pincode.data.loader.Dataset` (or anything with ``stats``,
    ``manifest``, ``series``, ``offsets(split)`` and ``window_s``); one without a manifest is taken as is.
    """
    stats = NormStats.coerce(dataset.stats)
    manifest = getattr(dataset, "manifest", None)
    if not isinstance(manifest, dict) or "phi" in manifest.get("stats", {}):
        return stats
    ranges = train_rows(dataset.offsets("train"), int(dataset.window_s))
    return dataclasses.replace(stats, phi=series_orientation(dataset.series, ranges))
