"""Window id -> row lookups of the analytic baselines that read a dataset's window index.

The per-robot calibrated unicycle and the ``unicycle_true_controls`` diagnostic keep, per global window
id, a 1-D array whose entry is -1 for an id the index does not list; :func:`known_window_ids` turns a
batch's ``window_id`` into numpy indices into such an array, refusing unknown ids by name.
"""

from __future__ import annotations

import numpy as np
import torch

from pincode.core.errors import DataError


def known_window_ids(window_id: torch.Tensor, lookup: np.ndarray, name: str, where: str) -> np.ndarray:
    """``(batch,)`` int64 window ids of ``window_id``, each listed in ``lookup`` (entry >= 0).

    Args:
        window_id: ``(batch,)`` global window ids (rows of ``index.parquet``).
        lookup: ``(max id + 1,)`` per-window array, -1 for an id the index does not list.
        name: the baseline, named in the error.
        where: which index, completing "not in the window index ..." in the error.

    Raises:
        DataError: an id outside ``lookup`` or marked unknown (the first five listed).
    """
    wid = window_id.detach().cpu().numpy().astype(np.int64).reshape(-1)
    known = (wid >= 0) & (wid < lookup.shape[0])
    known[known] = lookup[wid[known]] >= 0
    if not known.all():
        raise DataError(
            f"{name}: window ids {sorted(set(wid[~known].tolist()))[:5]} are not in the window index {where}"
        )
    return wid
