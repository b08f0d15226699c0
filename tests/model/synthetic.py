"""Synthetic fleets for the model and trainer tests: unicycle trajectories with biased, noisy odometry.

The robots move by a unicycle driven by *true* controls; the logged (reference) controls are the
true ones scaled and offset (like wheel slip and odometry bias) plus noise, so a learned model can
beat integrating the logged controls. Also writes a tiny dataset folder in the layout that
``pincode.data.loader.open_dataset`` reads.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

V_GAIN, OMEGA_GAIN, OMEGA_BIAS = 0.8, 1.15, 0.02
"""True motion = gain * logged control (+ bias)."""


def euler_unicycle(initial: torch.Tensor, controls: torch.Tensor, dt_s: float) -> torch.Tensor:
    """``(B, R, 3)``, ``(B, R, T, 2)`` -> ``(B, R, T, 3)`` forward-Euler poses (headings unwrapped)."""
    poses = [initial]
    state = initial
    for k in range(controls.shape[2] - 1):
        v, w = controls[:, :, k, 0], controls[:, :, k, 1]
        state = torch.stack(
            (
                state[..., 0] + dt_s * v * torch.cos(state[..., 2]),
                state[..., 1] + dt_s * v * torch.sin(state[..., 2]),
                state[..., 2] + dt_s * w,
            ),
            dim=-1,
        )
        poses.append(state)
    return torch.stack(poses, dim=2)


def fleet(n_windows: int, n_robots: int, horizon_s: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """``poses (N, R, H+1, 3)`` and logged ``controls (N, R, H+1, 2)`` float32 windows at 1 Hz."""
    g = np.random.default_rng(seed)
    t = horizon_s + 1
    # piecewise-constant true controls, segments of 5..20 s; a quarter of the robots idle
    v = np.zeros((n_windows, n_robots, t))
    w = np.zeros((n_windows, n_robots, t))
    for i in range(n_windows):
        for r in range(n_robots):
            k = 0
            moving = g.random() > 0.25
            while k < t:
                n = int(g.integers(5, 21))
                v[i, r, k : k + n] = g.uniform(0.2, 1.2) * moving
                w[i, r, k : k + n] = g.uniform(-0.3, 0.3) * moving
                k += n
    true = torch.from_numpy(np.stack((v, w), -1))
    initial = torch.from_numpy(
        np.stack(
            (
                g.uniform(0, 50, (n_windows, n_robots)),
                g.uniform(0, 30, (n_windows, n_robots)),
                g.uniform(-np.pi, np.pi, (n_windows, n_robots)),
            ),
            -1,
        )
    )
    # integrate the truth at 10 substeps per second, keep every 10th sample
    fine = true.repeat_interleave(10, dim=2)[:, :, : (t - 1) * 10 + 1]
    poses = euler_unicycle(initial, fine, 0.1)[:, :, ::10]
    poses = torch.cat((poses[..., :2], torch.atan2(torch.sin(poses[..., 2:]), torch.cos(poses[..., 2:]))), -1)
    logged = torch.stack(((true[..., 0] / V_GAIN), (true[..., 1] - OMEGA_BIAS * (true[..., 0] > 0)) / OMEGA_GAIN), -1)
    logged = logged + torch.from_numpy(g.normal(0, 0.01, logged.shape))
    return poses.float(), logged.float()


def write_dataset(
    folder: Path, n_train: int = 24, n_val: int = 8, n_robots: int = 3, window_s: int = 40, seed: int = 0
) -> Path:
    """A tiny dataset folder (manifest, series.npy, windows_{train,val}.npy) of :func:`fleet` windows."""
    folder.mkdir(parents=True, exist_ok=True)
    poses, controls = fleet(n_train + n_val, n_robots, window_s, seed)
    series = torch.cat((poses, controls), -1).reshape(-1, 5).numpy().astype(np.float32)  # slot-major rows
    t = window_s + 1
    offsets = (np.arange((n_train + n_val) * n_robots, dtype=np.int64) * t).reshape(n_train + n_val, n_robots)
    np.save(folder / "series.npy", series)
    np.save(folder / "windows_train.npy", offsets[:n_train])
    np.save(folder / "windows_val.npy", offsets[n_train:])
    train = series[: n_train * n_robots * t]
    stats = {
        "x_mean": float(train[:, 0].mean()),
        "y_mean": float(train[:, 1].mean()),
        "pos_std": float(
            np.sqrt(((train[:, 0] - train[:, 0].mean()) ** 2 + (train[:, 1] - train[:, 1].mean()) ** 2).mean() / 2)
        ),
        "v_std": float(train[:, 3].std()),
        "omega_std": float(train[:, 4].std()),
    }
    manifest = {
        "format": "pincode-dataset/1",
        "id": f"synthetic-{seed}",
        "window_s": window_s,
        "slide_s": 10,
        "top_n": n_robots,
        "stats": stats,
        "splits": {
            "train": {"windows": n_train, "first_window_id": 0},
            "val": {"windows": n_val, "first_window_id": n_train},
        },
    }
    (folder / "manifest.json").write_text(json.dumps(manifest), encoding="utf-8")
    return folder
