"""Training checkpoints: written atomically, read with ``torch.load(weights_only=True)`` only.

A checkpoint is a dict of tensors and plain values: ``model`` (the objective's state_dict),
``optimizer``, ``scheduler``, ``step``, ``epoch``, ``batch`` (sampler position: the next batch of
``epoch``), ``rng`` (torch CPU generator state), ``finished``, ``last_eval``, ``settings``.
Checkpoints with non-finite weights are never written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from pincode.core.atomic import atomic_path
from pincode.core.errors import DataError
from pincode.core.faults import fault_point


class NonFiniteError(DataError):
    """A loss, gradient or weight became NaN or infinite: the stage stops, nothing non-finite is saved."""


def nonfinite_parameters(module: nn.Module) -> list[str]:
    """Names of parameters or buffers holding a NaN or infinity."""
    return [
        name for name, t in module.state_dict().items() if torch.is_floating_point(t) and not torch.isfinite(t).all()
    ]


def save_checkpoint(path: str | Path, state: dict[str, Any], module: nn.Module) -> None:
    """Write ``state`` to ``path`` atomically, refusing if ``module``'s weights are not all finite."""
    bad = nonfinite_parameters(module)
    if bad:
        raise NonFiniteError(f"refusing to write checkpoint {path}: non-finite weights in {', '.join(bad[:5])}")
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
        fault_point("train.checkpoint.write")


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint` (never unpickles arbitrary objects)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"checkpoint {path} does not exist (nothing to resume)")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is a user-facing data error
        raise DataError(f"checkpoint {path} cannot be read: {exc}") from exc
