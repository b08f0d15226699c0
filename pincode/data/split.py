"""The day-based split: whole days to ``train``, ``val`` or ``test`` (DESIGN §4).

Days of an optional held-out test range (``test_start .. test_end``), or the last
``max(1, floor(test_fraction * n))`` days when ``test_fraction > 0``, go to ``test``; of the
remaining days in order, the first
``floor(train_fraction * n)`` train and the later ones validate (at least one of each when
``train_fraction < 1``). A window belongs to the split of its first sample's day and is dropped
when its last sample falls on a day of another split, so no two splits share a day or a second.
"""

from __future__ import annotations

import datetime as dt
import math

from pincode.core.errors import DataError
from pincode.data.config import DatasetConfig

SPLITS = ("train", "val", "test")
"""Split names, in the order their windows are numbered."""


def split_days(days: list[dt.date], config: DatasetConfig) -> dict[dt.date, str]:
    """Day -> split name for the sorted, distinct ``days`` that hold data.

    Raises:
        DataError: no days, or too few non-test days to give both a train and a val split.
    """
    days = sorted(set(days))
    if not days:
        raise DataError("no days with 1 Hz data to split")
    test = config.test_range
    test_days = [d for d in days if test is not None and test[0] <= d <= test[1]]
    if config.test_fraction > 0:
        if len(days) < 3:
            raise DataError(
                f"test_fraction = {config.test_fraction} needs at least 3 days with data (train, val and "
                f"test), got {len(days)} ({days[0]} .. {days[-1]})"
            )
        n_test = max(1, math.floor(config.test_fraction * len(days) + 1e-9))
        test_days = days[-n_test:]
    rest = [d for d in days if d not in set(test_days)]
    if not rest:
        raise DataError(f"every day with data ({days[0]} .. {days[-1]}) is in the test range; nothing to train on")
    if config.train_fraction >= 1.0:
        n_train = len(rest)
    else:
        if len(rest) < 2:
            raise DataError(
                f"a train/val split needs at least 2 days with data outside the test range, got "
                f"{len(rest)} ({rest[0]}); add days or set train_fraction = 1.0"
            )
        n_train = min(max(1, math.floor(config.train_fraction * len(rest) + 1e-9)), len(rest) - 1)
    out = {d: ("train" if i < n_train else "val") for i, d in enumerate(rest)}
    out.update({d: "test" for d in test_days})
    return dict(sorted(out.items()))
