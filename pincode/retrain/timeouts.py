"""Wall-clock limits of an unattended retrain (profile table ``[timeouts]``; docs/operations.md).

The deployment runs one retrain at a time (``concurrency_limit: 1``, ``ENQUEUE``), so a run that
hangs would hold the slot and silently block every later month. ``flows/`` gives each stage of the
monthly retrain a Prefect ``timeout_seconds`` from these limits: the run past its limit fails
(state ``TimedOut``), its failure hook writes an alert, and the next month's run takes the slot.
The library only holds the numbers; nothing here knows Prefect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from pincode.core.config import require

HOUR_S = 3600.0


def _is_seconds(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


@dataclass(frozen=True)
class TimeoutConfig:
    """Seconds each part of the monthly retrain may run before it fails as timed out (``[timeouts]``).

    The defaults are generous (a day for the run: a monthly retrain stuck for a day is found long
    before the next month); the demo profile sets minutes, production hours.
    """

    retrain_s: float = 24 * HOUR_S
    """The whole ``monthly-retrain`` flow run, from its start to the gate's verdict [s]."""

    ingest_s: float = 6 * HOUR_S
    """The ``ingest-month`` sub-flow: landing the month, checking and resampling each day [s]."""

    dataset_s: float = 6 * HOUR_S
    """The ``build-dataset`` sub-flow: the windows of the month [s]."""

    train_s: float = 18 * HOUR_S
    """The ``train-forecaster`` sub-flow: every training stage and every learned baseline [s]."""

    train_stage_s: float = 12 * HOUR_S
    """Each training task (``train-autoencoder``, ``train-cde``, each ``train-curriculum-*``, each
    ``train-baseline-*``) [s]; at most ``train_s``. A stage past it is not retried."""

    evaluate_s: float = 6 * HOUR_S
    """The ``evaluate-and-register`` sub-flow: evaluation, the champion's re-evaluation, registry, gate [s]."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            require(
                _is_seconds(value),
                f"timeouts.{f.name} must be a positive number of seconds, got {value!r} "
                f"(a limit cannot be switched off: set a large one instead)",
            )
        for name in ("ingest_s", "dataset_s", "train_s", "evaluate_s"):
            require(
                getattr(self, name) <= self.retrain_s,
                f"timeouts.{name} ({getattr(self, name):g} s) exceeds timeouts.retrain_s ({self.retrain_s:g} s), "
                f"the limit of the whole run it is part of: raise retrain_s or lower {name}",
            )
        require(
            self.train_stage_s <= self.train_s,
            f"timeouts.train_stage_s ({self.train_stage_s:g} s) exceeds timeouts.train_s ({self.train_s:g} s), "
            f"the limit of the training it is part of: raise train_s or lower train_stage_s",
        )
