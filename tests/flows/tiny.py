"""Tiny pose logs (DESIGN §2 format, one Parquet file per day) and a tiny profile for the flow tests.

Robots drive smooth unicycle paths (varying v, omega) at about 1 Hz with a little jitter, so the
whole pipeline (ingest, resample, windows, training, evaluation) has real work to do in seconds.
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

MONTH = "2026-01"
DAYS = ("2026-01-05", "2026-01-06", "2026-01-07")


def write_source(
    folder: Path,
    robots: int = 3,
    minutes: int = 12,
    seed: int = 0,
    days=DAYS,
    v_scale: float = 1.0,
    omega_bias: float = 0.0,
) -> Path:
    """``folder/poses_YYYY-MM-DD.parquet`` for each day: ``robots`` robots, ``minutes`` of driving from 08:00.

    The logged odometry is ``v_scale * v`` and ``omega + omega_bias`` [rad/s] (a wheel-radius error and a
    gyro bias, as in the simulator), so a model can learn what the raw unicycle gets wrong."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    n = minutes * 60
    for day in days:
        t0 = dt.datetime.fromisoformat(day).replace(hour=8, tzinfo=dt.timezone.utc).timestamp()
        cols = {k: [] for k in ("robot_id", "ts", "x", "y", "theta", "v", "omega")}
        for r in range(robots):
            t = t0 + np.arange(n) + rng.uniform(0.0, 0.2, n) + r * 0.37
            v = 0.8 + 0.4 * np.sin(np.arange(n) / (40 + 7 * r) + r)
            omega = 0.25 * np.sin(np.arange(n) / (25 + 5 * r) + 2 * r)
            theta = np.cumsum(omega) + r
            x = 5.0 * r + np.cumsum(v * np.cos(theta))
            y = np.cumsum(v * np.sin(theta))
            cols["robot_id"] += [f"r{r:02d}"] * n
            cols["ts"].append(np.round(t * 1e6).astype(np.int64))
            for k, a in (
                ("x", x),
                ("y", y),
                ("theta", np.angle(np.exp(1j * theta))),
                ("v", v_scale * v),
                ("omega", omega + omega_bias),
            ):
                cols[k].append(a)
        table = pa.table(
            {
                "robot_id": cols["robot_id"],
                "ts": pa.array(np.concatenate(cols["ts"]), type=pa.timestamp("us", tz="UTC")),
                **{k: np.concatenate(cols[k]) for k in ("x", "y", "theta", "v", "omega")},
            }
        )
        pq.write_table(table, folder / f"poses_{day}.parquet")
    return folder


PROFILE = """
[ingest]

[dataset]
window_s = 60
slide_s = 30
top_n = 2
train_fraction = 0.6
test_fraction = 0.34

[model]
n_robots = 2
latent_per_robot = 2
ae_hidden = 16
ae_layers = 2
field_hidden = 16
field_hidden_layers = 1

[train]
ae_horizon_s = 60
horizon_s = {horizon_s}
curriculum_horizons_s = [40, 60]
eval_every = 1000
eval_windows = 8

[train.cde]
epochs = 50
max_steps = {steps}
batch_size = 8

[train.curriculum]
epochs = 1
max_steps = 1
batch_size = 8

[train.autoencoder]
epochs = 50
max_steps = {ae_steps}
batch_size = 8

[evaluate]
split = "test"
stride = 1
interval_block_s = 60
horizons_s = [5, 10, 20]
curriculum_horizons_s = [40, 60]
batch_size = 32
histogram_horizon_s = 20
examples = 1

[evaluate.learned]
# the tiny CDE has too few parameters to size a GRU to; a fixed small budget instead
target_params = 2000
param_tolerance = 0.3
layers = 1

[gates]
horizon_s = 20
max_ade_m = 1000.0
unicycle_margin = {unicycle_margin}
champion_margin = 0.0
"""


def write_profile(
    path: Path,
    steps: int = 2,
    ae_steps: int = 2,
    horizon_s: int = 20,
    unicycle_margin: float = 0.05,
    model_name: str = "pincode-forecaster",
    alerts: dict | None = None,
    timeouts: dict | None = None,
) -> Path:
    """A tiny profile at ``path``: ``steps`` CDE steps, ``ae_steps`` autoencoder steps.

    ``horizon_s`` longer than the 60 s windows makes the CDE stage fail with a DataError (after the
    autoencoder trained). The gate has a real margin (``unicycle_margin``, default 5 %), so the tiny,
    undertrained model is rejected on quality, as a production gate would reject it. Alerts go to
    ``alerts.jsonl`` beside the profile unless ``alerts`` (the ``[alerts]`` keys) says otherwise, never
    into the checkout's ``.state``; ``timeouts`` are ``[timeouts]`` keys.
    """
    text = PROFILE.format(steps=steps, ae_steps=ae_steps, horizon_s=horizon_s, unicycle_margin=unicycle_margin)
    text += f'\n[tracking]\nmodel_name = "{model_name}"\n'
    for table, values in (
        ("alerts", {"file": str(path.parent / "alerts.jsonl"), **(alerts or {})}),
        ("timeouts", timeouts),
    ):
        if values:
            text += f"\n[{table}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in values.items())
    path.write_text(text)
    return path
