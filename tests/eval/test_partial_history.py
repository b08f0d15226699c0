"""Robots with a partial history are reported apart: a gap in a robot's history marks its trajectory, and the
JSON and the results section give the ADE over those robots and over the others (recounted here)."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from eval_fleet import synthetic_batches

from pincode.baselines.unicycle import UnicycleForecaster
from pincode.eval.evaluate import evaluate_batches
from pincode.report.results_doc import history_section


def _with_history(batches, gaps: set[tuple[int, int, int]]):
    """Each batch with a finite 20 s history, NaN at one second for the (batch, window, robot) in ``gaps``."""
    out = []
    for k, b in enumerate(batches):
        history = torch.zeros(b.poses.shape[0], b.poses.shape[1], 20, 5)
        for kk, i, j in gaps:
            if kk == k:
                history[i, j, 7] = float("nan")
        out.append(dataclasses.replace(b, history=history))
    return out


def test_a_gap_in_the_history_marks_that_trajectory_and_both_ades_are_recounted():
    batches = _with_history(synthetic_batches(), {(0, 1, 2), (1, 0, 0)})
    res = evaluate_batches({"unicycle": UnicycleForecaster()}, batches, (5, 30), dataset_id="synthetic", window_s=30)
    mask = res.partial_history
    assert mask is not None and mask.shape == (res.windows * res.robots,) and int(mask.sum()) == 2
    first = batches[0].poses.shape[0]
    assert mask[1 * res.robots + 2] and mask[(first + 0) * res.robots + 0]
    traj = res.models["unicycle"].metrics[30].trajectory_ade_m
    doc = res.to_json()
    assert doc["partial_history_trajectories"] == 2
    entry = doc["models"]["unicycle"]
    assert entry["ade_partial_history_m"]["30"] == float(traj[mask].mean())
    assert entry["ade_full_history_m"]["30"] == float(traj[~mask].mean())
    assert not np.isclose(entry["ade_partial_history_m"]["30"], entry["ade_full_history_m"]["30"])
    text = history_section(doc, 30)
    assert "2 of 36 trajectories" in text and f"{entry['ade_partial_history_m']['30']:.3f}" in text


def test_without_a_history_nothing_is_split():
    res = evaluate_batches({"unicycle": UnicycleForecaster()}, synthetic_batches(), (5,), dataset_id="s", window_s=30)
    doc = res.to_json()
    assert res.partial_history is None and "partial_history_trajectories" not in doc
    assert "ade_partial_history_m" not in doc["models"]["unicycle"] and history_section(doc, 5) == ""
