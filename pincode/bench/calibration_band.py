"""Which refit band of the odometry calibration (:mod:`pincode.data.calibration`) forecasts best, on val days.

``python -m pincode.bench.calibration_band --dataset DS [--split val] [--stride 1]`` fits the
calibration on the dataset's train days once per candidate band (``TRIM_SIGMAS s0 + TRIM_RELATIVE
|prediction|``; ``none``: no trimming) and prints ADE@60 s of the fleet and per-robot calibrated
unicycles as a fraction of the raw unicycle's on the same windows of ``--split``, with the share of
steps each band drops. This is the measurement behind ``TRIM_SIGMAS`` and ``TRIM_RELATIVE``.

The band is a choice, so it is scored on validation days only: ``--split test`` is refused (test days
serve only the reported and gated figures, docs/dataset.md).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np
import torch

CANDIDATES: tuple[tuple[float, float], ...] = ((5.0, 0.5), (10.0, 1.0), (math.inf, 0.0))
"""``(TRIM_SIGMAS, TRIM_RELATIVE)`` pairs compared; ``inf`` keeps every gated step (no trimming)."""


def _ade(pred: torch.Tensor, truth: torch.Tensor, horizon_s: int) -> float:
    err = torch.linalg.vector_norm(pred[..., 1 : horizon_s + 1, :2] - truth[..., 1 : horizon_s + 1, :2], dim=-1)
    return float(err.mean())


def sweep(
    dataset_path: str,
    split: str = "val",
    stride: int = 1,
    horizon_s: int = 60,
    candidates: tuple[tuple[float, float], ...] = CANDIDATES,
) -> list[dict]:
    """Rows ``{"band", "trimmed_fraction", "fleet_ratio", "per_robot_ratio", ...}`` (module docstring).

    Raises:
        ValueError: ``split`` is ``test`` (a choice is never made on test days).
    """
    from pincode.baselines.calibrated_unicycle import CalibratedUnicycleForecaster
    from pincode.core.unicycle import integrate_unicycle
    from pincode.data import calibration as cal
    from pincode.data.loader import open_dataset

    if split == "test":
        raise ValueError("the calibration band is a choice: score it on val (or train) days, never on test days")
    ds = open_dataset(dataset_path)
    idx = np.arange(0, ds.n_windows(split), stride)
    if idx.size == 0:
        raise ValueError(f"dataset {ds.id} has no {split} window")
    batch = ds.take(split, idx, horizon_s)
    truth = batch.poses.double()
    raw = _ade(integrate_unicycle(batch.initial_pose.double(), batch.controls.double(), 1.0), truth, horizon_s)
    robot_ids = cal.window_robot_ids(ds)
    saved = cal.TRIM_SIGMAS, cal.TRIM_RELATIVE
    rows = []
    try:
        for sigmas, relative in candidates:
            cal.TRIM_SIGMAS, cal.TRIM_RELATIVE = sigmas, relative
            fit = cal.fit_calibration(ds)
            band = "none" if math.isinf(sigmas) else f"{sigmas:g} s0 + {relative:g} |prediction|"
            out: dict[str, Any] = {"band": band}
            for per_robot in (False, True):
                model = CalibratedUnicycleForecaster(fit, per_robot, robot_ids)
                with torch.no_grad():
                    pred = model.forecast_windows(batch.initial_pose, batch.controls, 1.0, batch.window_id)
                key = "per_robot_ratio" if per_robot else "fleet_ratio"
                out[key] = _ade(pred.double(), truth, horizon_s) / raw
            gated = fit.fitted_on["steps_gated"]
            out["trimmed_fraction"] = fit.fitted_on["trimmed"]["heading"] / gated if gated else 0.0
            out["unicycle_ade_m"] = raw
            rows.append(out)
    finally:
        cal.TRIM_SIGMAS, cal.TRIM_RELATIVE = saved
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--split", default="val", choices=("train", "val"))
    parser.add_argument("--stride", type=int, default=1)
    args = parser.parse_args(argv)
    for row in sweep(args.dataset, args.split, args.stride):
        print(
            f"{row['band']:>28}: trimmed {100 * row['trimmed_fraction']:.2f} % of steps, ADE@60 "
            f"{row['fleet_ratio']:.3f}x (fleet) / {row['per_robot_ratio']:.3f}x (per robot) the unicycle's "
            f"{row['unicycle_ade_m']:.3f} m"
        )


if __name__ == "__main__":
    main()
