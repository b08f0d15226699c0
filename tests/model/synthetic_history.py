"""A tiny dataset folder whose windows carry each robot's own past (``manifest.json`` ``history_s``).

Each robot slot is one :func:`tests.model.synthetic.fleet` trajectory of ``history_s + window_s``
seconds: its first ``history_s`` samples are the window's history (what ``[dataset] history_s``
stores), the rest the window, so the history is the same robot's motion with the same odometry error.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from pincode.model.config import ModelConfig
from tests.model.synthetic import fleet


def full_model_config(history_s: int, **overrides) -> ModelConfig:
    """A tiny per_robot PINCoDE for 3 robots that reads every input (controls, heading, ``history_s`` s of
    history with the online calibration and the learnt correction) on the unicycle prior; ``overrides``
    change any field."""
    fields = dict(
        layout="per_robot",
        n_robots=3,
        latent_per_robot=4,
        ae_skip=True,
        ae_hidden=8,
        ae_layers=2,
        field_hidden=8,
        field_hidden_layers=1,
        unicycle_prior=True,
        field_inputs="latent_controls",
        history_s=history_s,
        history_hidden=8,
        history_features=4,
        history_correction=True,
        history_calibration=True,
    )
    return ModelConfig(**{**fields, **overrides})


def write_history_dataset(
    folder: Path,
    n_train: int = 16,
    n_val: int = 8,
    n_robots: int = 3,
    window_s: int = 30,
    history_s: int = 10,
    seed: int = 0,
) -> Path:
    """The dataset folder (manifest, series.npy, windows_{train,val}.npy) with ``history_s`` of history."""
    folder.mkdir(parents=True, exist_ok=True)
    n = n_train + n_val
    poses, controls = fleet(n, n_robots, history_s + window_s, seed)
    rows = history_s + window_s + 1
    series = torch.cat((poses, controls), -1).reshape(-1, 5).numpy().astype(np.float32)  # slot-major rows
    offsets = (np.arange(n * n_robots, dtype=np.int64) * rows + history_s).reshape(n, n_robots)
    np.save(folder / "series.npy", series)
    np.save(folder / "windows_train.npy", offsets[:n_train])
    np.save(folder / "windows_val.npy", offsets[n_train:])
    window_rows = series[(offsets[:n_train, :, None] + np.arange(window_s + 1)).reshape(-1)]
    centred = window_rows[:, :2] - window_rows[:, :2].mean(0)
    stats = {
        "x_mean": float(window_rows[:, 0].mean()),
        "y_mean": float(window_rows[:, 1].mean()),
        "pos_std": float(np.sqrt((centred**2).sum(1).mean() / 2)),
        "v_std": float(window_rows[:, 3].std()),
        "omega_std": float(window_rows[:, 4].std()),
    }
    manifest = {
        "format": "pincode-dataset/1",
        "id": f"synthetic-history-{seed}",
        "window_s": window_s,
        "slide_s": 10,
        "top_n": n_robots,
        "history_s": history_s,
        "stats": stats,
        "splits": {
            "train": {"windows": n_train, "first_window_id": 0},
            "val": {"windows": n_val, "first_window_id": n_train},
        },
    }
    (folder / "manifest.json").write_text(json.dumps(manifest), encoding="utf-8")
    return folder
