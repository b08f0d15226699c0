"""Learned-baseline artifacts: a folder with ``weights.safetensors`` and ``config.json`` (never pickle).

``config.json``: ``{"kind": "baseline", "name": ..., "spec": NetSpec, "params": int, "trained": {...}}``.
The folder is written under a hidden temporary name and swapped in whole, so a reader never sees a
half-written artifact.
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from pincode.baselines.registry import build_learned
from pincode.baselines.residual import ResidualForecaster
from pincode.baselines.sizing import count_parameters
from pincode.baselines.spec import NetSpec
from pincode.core.atomic import TMP_PREFIX, replace_dir_atomic
from pincode.core.checksums import sha256_file
from pincode.core.errors import DataError

KIND = "baseline"
WEIGHTS = "weights.safetensors"
CONFIG = "config.json"


def is_baseline_artifact(folder: str | Path) -> bool:
    """Whether ``folder`` holds a learned-baseline artifact (its ``config.json`` says ``kind: baseline``)."""
    path = Path(folder) / CONFIG
    if not path.is_file():
        return False
    try:
        return json.loads(path.read_text()).get("kind") == KIND
    except (json.JSONDecodeError, AttributeError):
        return False


def save_baseline(model: ResidualForecaster, folder: str | Path, trained: dict[str, Any] | None = None) -> Path:
    """Write ``model`` to ``folder`` atomically; ``trained`` (JSON-able) records how it was trained."""
    final = Path(folder)
    final.parent.mkdir(parents=True, exist_ok=True)
    staged = final.with_name(f"{TMP_PREFIX}{final.name}.{uuid.uuid4().hex[:8]}")
    staged.mkdir()
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    save_file(state, str(staged / WEIGHTS))
    meta = {
        "kind": KIND,
        "name": model.spec.name,
        "spec": model.spec.to_dict(),
        "params": count_parameters(model),
        "trained": trained or {},
        "weights_sha256": sha256_file(staged / WEIGHTS),
    }
    (staged / CONFIG).write_text(json.dumps(meta, indent=2, sort_keys=True))
    replace_dir_atomic(staged, final)
    return final


def read_baseline_config(folder: str | Path) -> dict[str, Any]:
    """The ``config.json`` of a baseline artifact; :class:`DataError` naming the file if it is not one."""
    path = Path(folder) / CONFIG
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise DataError(f"{path}: no such file (not a baseline artifact)") from exc
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: invalid JSON: {exc}") from exc
    if meta.get("kind") != KIND or "spec" not in meta:
        raise DataError(f"{path}: not a baseline artifact (kind {meta.get('kind')!r})")
    return meta


def load_baseline(folder: str | Path, device: str | torch.device = "cpu") -> ResidualForecaster:
    """Rebuild the baseline saved in ``folder`` (weights via safetensors), in eval mode."""
    meta = read_baseline_config(folder)
    try:
        spec = NetSpec.from_dict(meta["spec"])
    except (TypeError, ValueError) as exc:
        raise DataError(f"{Path(folder) / CONFIG}: bad spec: {exc}") from exc
    model = build_learned(spec)
    weights = Path(folder) / WEIGHTS
    if not weights.is_file():
        raise DataError(f"{weights}: missing weights file")
    if "weights_sha256" in meta and sha256_file(weights) != meta["weights_sha256"]:  # older artifacts lack it
        raise DataError(f"{weights}: does not match the SHA-256 recorded in {CONFIG}; refusing to load it")
    try:
        model.load_state_dict(load_file(str(weights)))
    except RuntimeError as exc:
        raise DataError(f"{weights}: weights do not match the spec in {CONFIG}: {exc}") from exc
    return model.to(device).eval()
