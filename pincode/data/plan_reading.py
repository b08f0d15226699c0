"""How a dataset's plans are read into known-at-t0 references, fitted on its train days.

A plan says where and when a robot is to come to rest; how it gets there between waypoints is a
reading (:class:`pincode.data.plan_controls.PlanKinematics`). Three of its settings depend on the fleet:
how far robots run behind their plans (``lag_s``: controller and actuator lag, the settle at each
stop), how slow a leg may still be driven rather than waited out (``max_stretch``: a robot
following a slower one drives its whole leg slowly), and whether a robot found standing at the start
while its plan has it under way is read from where it stands (``anchor_below_mps``: it runs behind
that leg). They are chosen on the **train** days (never
on validation or test days) by the ADE at ``horizon_s`` of dead reckoning on the known references
from the causal start (:func:`dead_reckon`, the unicycle's reading to second order), over a grid;
the result is stored as ``plan_reading.json`` beside the dataset's stats and read by every
known-input batch (:meth:`pincode.data.loader.Dataset.take`), so training, evaluation and the
live forecast read the plans the same way.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np

from pincode.core.arcs import propagate
from pincode.core.atomic import write_text_atomic
from pincode.data.plan_controls import PlanKinematics

PLAN_READING = "plan_reading.json"
READING_VERSION = 2
"""Version of the reading (2: the anchor and the half-turn direction); a stored fit of another version is
refitted."""
LAGS_S = (0.0, 0.5, 1.0, 1.5)
"""Lags tried [s]."""
STRETCHES = (1.0 / 0.7, 2.0, 3.0, 5.0, 8.0)
"""Slowest-run multiples tried."""
ANCHORS_MPS = (0.0, 0.3)
"""Re-anchoring speeds tried [m/s] (0: never)."""
FIT_WINDOWS = 300
"""Train windows the fit reads (evenly spaced over the split)."""
FIT_HORIZON_S = 60


def fit_plan_reading(dataset: Any, windows: int = FIT_WINDOWS, horizon_s: int = FIT_HORIZON_S) -> dict[str, Any]:
    """The grid point of (``lag_s``, ``max_stretch``, ``anchor_below_mps``) with the lowest unicycle
    ADE@``horizon_s`` on the train windows' known references; returns
    ``{"lag_s", "max_stretch", "anchor_below_mps", "ade_m", "grid": [...], "windows"}``."""
    n = dataset.n_windows("train")
    idx = np.unique(np.linspace(0, n - 1, min(windows, n)).astype(np.int64))
    horizon_s = min(horizon_s, dataset.window_s)
    base = dataset.take("train", idx, horizon_s, inputs="known", kinematics=PlanKinematics())
    starts, ids = dataset.slots("train")
    start_pose = base.poses[:, :, 0].numpy().astype(np.float64)
    speed = base.controls[:, :, 0, 0].numpy().astype(np.float64)
    grid = []
    for lag in LAGS_S:
        for stretch in STRETCHES:
            for anchor in ANCHORS_MPS:
                kin = dataclasses.replace(PlanKinematics(), lag_s=lag, max_stretch=stretch, anchor_below_mps=anchor)
                refs, _ = dataset.known_plans.references(ids[idx], starts[idx], horizon_s, start_pose, kin, speed)
                refs[:, :, 0] = base.controls[:, :, 0].numpy()
                pred = dead_reckon(start_pose, refs.astype(np.float64))
                err = np.linalg.norm(pred[..., 1:, :2] - base.poses[..., 1:, :2].numpy(), axis=-1).mean()
                grid.append({"lag_s": lag, "max_stretch": stretch, "anchor_below_mps": anchor, "ade_m": float(err)})
    best = min(grid, key=lambda g: g["ade_m"])
    return {**best, "grid": grid, "windows": int(idx.shape[0]), "horizon_s": horizon_s, "split": "train"}


def dead_reckon(start: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """``(..., T, 3)`` poses from ``start (..., 3)`` and 1 Hz ``controls (..., T, 2)``: each second an exact arc
    at the mean of the rates at its ends (the unicycle's reading of the same samples, to second order)."""
    poses = np.empty((*controls.shape[:-1], 3))
    poses[..., 0, :] = start
    lead = start.shape[:-1]
    for k in range(controls.shape[-2] - 1):
        rates = 0.5 * (controls[..., k, :] + controls[..., k + 1, :])
        moved = propagate(poses[..., k, :].reshape(-1, 3), rates.reshape(-1, 2), np.ones(int(np.prod(lead))))
        poses[..., k + 1, :] = moved.reshape(*lead, 3)
    return poses


def load_or_fit_plan_reading(dataset: Any) -> PlanKinematics:
    """The dataset's fitted plan reading (``plan_reading.json``), fitted and stored when missing."""
    path = dataset.path / PLAN_READING
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("dataset") != dataset.id or doc.get("version") != READING_VERSION:
            raise ValueError("another dataset's or another reading's fit")
    except (OSError, ValueError):
        doc = {"dataset": dataset.id, "version": READING_VERSION, **fit_plan_reading(dataset)}
        write_text_atomic(path, json.dumps(doc, indent=1))
    return dataclasses.replace(
        PlanKinematics(),
        lag_s=float(doc["lag_s"]),
        max_stretch=float(doc["max_stretch"]),
        anchor_below_mps=float(doc["anchor_below_mps"]),
    )
