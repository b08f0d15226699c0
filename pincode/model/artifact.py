"""The self-describing model artifact (DESIGN §5): safetensors weights plus ``config.json``.

A folder::

    MODEL/
      weights.safetensors   every parameter, by its state_dict name (fp32)
      config.json           {"format": 1, "kind": "pincode", "model": {ModelConfig},
                             "stats": {NormStats}, "code_version": {...},
                             "weights_sha256": "<hex of weights.safetensors>"}

:func:`load_artifact` rebuilds the model from our own code (``ModelConfig`` -> ``PINCoDE``), checks
the weights file against the recorded SHA-256 and loads tensors with safetensors: nothing is ever
unpickled. The folder is written under a temporary name and swapped in whole.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

import pincode
from pincode.core.atomic import replace_dir_atomic, temporary_sibling
from pincode.core.checksums import sha256_file
from pincode.core.config import from_mapping
from pincode.core.errors import DataError
from pincode.core.stats import NormStats
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE

FORMAT = 1
WEIGHTS = "weights.safetensors"
CONFIG = "config.json"


def code_version() -> dict[str, str]:
    """``{"package": version, "git_commit": sha or "unknown", "git_dirty": "true"/"false"/"unknown"}``."""
    root = Path(pincode.__file__).resolve().parent.parent
    info = {"package": pincode.__version__, "git_commit": "unknown", "git_dirty": "unknown"}
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        if sha.returncode == 0:
            info["git_commit"] = sha.stdout.strip()
            dirty = subprocess.run(
                ["git", "status", "--porcelain", "--", "pincode"], cwd=root, capture_output=True, text=True, timeout=10
            )
            info["git_dirty"] = "true" if dirty.stdout.strip() else "false"
    except (OSError, subprocess.SubprocessError):
        pass
    return info


def save_artifact(model: PINCoDE, folder: str | Path, extra: dict[str, Any] | None = None) -> Path:
    """Write ``model`` as an artifact folder (replacing any previous one atomically); returns the folder.

    ``extra`` (JSON-able, e.g. training metrics, dataset id) is stored under ``"extra"``.
    """
    final = Path(folder)
    final.parent.mkdir(parents=True, exist_ok=True)
    staged = temporary_sibling(final)
    staged.mkdir()
    try:
        tensors = {k: v.detach().float().contiguous().cpu() for k, v in model.state_dict().items()}
        for name, tensor in tensors.items():
            if not torch.isfinite(tensor).all():
                raise DataError(f"refusing to save a model with non-finite weights in {name}")
        save_file(tensors, str(staged / WEIGHTS), metadata={"format": str(FORMAT)})
        document = {
            "format": FORMAT,
            "kind": "pincode",
            "name": model.name,
            "model": dataclasses.asdict(model.config),
            "stats": model.stats.to_dict(),
            "code_version": code_version(),
            "weights_sha256": sha256_file(staged / WEIGHTS),
            "extra": extra or {},
        }
        (staged / CONFIG).write_text(json.dumps(document, indent=2, sort_keys=True) + "\n", encoding="utf-8")
        replace_dir_atomic(staged, final)
    finally:
        if staged.exists():
            shutil.rmtree(staged, ignore_errors=True)
    return final


def read_artifact_config(folder: str | Path) -> dict[str, Any]:
    """The parsed ``config.json`` of an artifact folder (clear errors for a missing or bad file)."""
    path = Path(folder) / CONFIG
    if not path.is_file():
        raise DataError(f"model artifact {folder}: {CONFIG} not found (not a model folder?)")
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise DataError(f"model artifact {path}: invalid JSON: {exc}") from exc
    if document.get("format") != FORMAT or document.get("kind") != "pincode":
        raise DataError(
            f"model artifact {path}: unsupported format/kind {document.get('format')}/{document.get('kind')}"
        )
    return document


def load_artifact(folder: str | Path) -> PINCoDE:
    """Rebuild the model of an artifact folder from our code and its safetensors weights (eval mode)."""
    folder = Path(folder)
    document = read_artifact_config(folder)
    weights = folder / WEIGHTS
    if not weights.is_file():
        raise DataError(f"model artifact {folder}: {WEIGHTS} not found")
    if sha256_file(weights) != document.get("weights_sha256"):
        raise DataError(
            f"model artifact {folder}: {WEIGHTS} does not match the SHA-256 recorded in {CONFIG} "
            f"(truncated or changed since it was saved; {weights.stat().st_size} bytes now)"
        )
    config = from_mapping(ModelConfig, document["model"], f"model artifact {folder / CONFIG} [model]")
    stats = from_mapping(NormStats, document["stats"], f"model artifact {folder / CONFIG} [stats]")
    model = PINCoDE(config, stats)
    try:
        state = load_file(str(weights))
    except Exception as exc:  # noqa: BLE001 - SafetensorError and OS errors alike
        raise DataError(f"model artifact {folder}: {WEIGHTS} is not a readable safetensors file: {exc}") from exc
    missing, unexpected = set(model.state_dict()) - set(state), set(state) - set(model.state_dict())
    if missing or unexpected:
        raise DataError(
            f"model artifact {folder}: weights do not fit the config "
            f"(missing {sorted(missing)[:5]}, unexpected {sorted(unexpected)[:5]})"
        )
    model.load_state_dict(state)
    model.eval()
    return model
