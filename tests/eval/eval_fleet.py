"""Tiny synthetic fleets for the evaluation tests (generated, never stored)."""

from __future__ import annotations

import math

import torch

from pincode.core.unicycle import integrate_unicycle
from pincode.data.batch import WindowBatch


def synthetic_batches(n_windows=12, robots=3, window_s=30, batch_size=5, seed=0):
    """Windows where half the robots drive arcs with a heading drift the unicycle does not know and
    the others stand still; controls are the true ``(v, omega)``."""
    g = torch.Generator().manual_seed(seed)
    init = torch.rand(n_windows, robots, 3, generator=g) * torch.tensor([40.0, 20.0, 2 * math.pi]) - torch.tensor(
        [0, 0, math.pi]
    )
    controls = torch.zeros(n_windows, robots, window_s + 1, 2)
    moving = torch.rand(n_windows, robots, generator=g) < 0.6
    controls[..., 0] = (0.5 + torch.rand(n_windows, robots, 1, generator=g)) * moving[..., None]
    controls[..., 1] = (
        0.2
        * torch.sin(torch.linspace(0, 3, window_s + 1) + torch.rand(n_windows, robots, 1, generator=g) * 6)
        * moving[..., None]
    )
    drifted = controls.clone()
    drifted[..., 1] += 0.02 * moving[..., None]  # slip: the truth turns a little more than commanded
    poses = integrate_unicycle(init, drifted, 1.0)
    ids = torch.arange(n_windows)
    return [
        WindowBatch(poses[i : i + batch_size], controls[i : i + batch_size], ids[i : i + batch_size])
        for i in range(0, n_windows, batch_size)
    ]


class Oracle:
    """Returns the ground truth of the batches it was given, in order (scores zero)."""

    name = "oracle"

    def __init__(self, batches):
        self.truth = [b.poses for b in batches]
        self.calls = 0

    def forecast(self, initial_pose, controls, dt_s):
        poses = self.truth[self.calls][:, :, : controls.shape[2]]
        self.calls += 1
        assert torch.equal(poses[:, :, 0], initial_pose)
        return poses.clone()


def write_fake_dataset(root, train_batches, val_batches, dataset_id="fake-ds"):
    """A dataset folder in the documented layout (manifest.json, series.npy, windows_<split>.npy) from batches.

    Each robot slot of each window gets its own ``W + 1`` rows in ``series.npy``.
    """
    import json
    from pathlib import Path

    import numpy as np

    from pincode.data.dataset_format import FORMAT

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    rows, offsets, splits, first = [], {}, {}, 0
    for split, batches in (("train", train_batches), ("val", val_batches)):
        poses = torch.cat([b.poses for b in batches])
        controls = torch.cat([b.controls for b in batches])
        n, robots, steps, _ = poses.shape
        block = torch.cat((poses, controls), dim=-1).reshape(n * robots * steps, 5).numpy().astype(np.float32)
        start = sum(r.shape[0] for r in rows)
        rows.append(block)
        offsets[split] = (start + np.arange(n * robots, dtype=np.int64) * steps).reshape(n, robots)
        splits[split] = {"windows": n, "first_window_id": first}
        first += n
    series = np.concatenate(rows)
    np.save(root / "series.npy", series)
    for split, off in offsets.items():
        np.save(root / f"windows_{split}.npy", off)
    stats = {
        "x_mean": float(series[:, 0].mean()),
        "y_mean": float(series[:, 1].mean()),
        "pos_std": float(series[:, :2].std()),
        "v_std": float(series[:, 3].std()) or 1.0,
        "omega_std": float(series[:, 4].std()) or 1.0,
    }
    manifest = {
        "format": FORMAT,
        "id": dataset_id,
        "window_s": steps - 1,
        "top_n": robots,
        "splits": splits,
        "stats": stats,
    }
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root
