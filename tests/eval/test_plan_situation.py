"""Deployable evaluations split every model's ADE by what the plans known at the start told: a plan that
covers the horizon (robot under way or standing), one that ends within it, or none. The classes come from
the batch's plan coverage and the newest record's speed, and each ADE is recounted here from the
per-trajectory errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from eval_fleet import synthetic_batches

from pincode.baselines.stationary import StationaryForecaster
from pincode.baselines.unicycle import UnicycleForecaster
from pincode.eval.evaluate import evaluate_batches
from pincode.eval.plan_situation import (
    PLAN_SITUATIONS,
    STANDING_BELOW_MPS,
    plan_ahead_s,
    plan_situations,
    situation_counts,
    split_by_situation,
)
from pincode.report.results_doc import plan_section

WINDOW_S = 30


def test_the_classes_come_from_the_plan_ahead_and_the_start_speed():
    ahead = plan_ahead_s(np.array([1.0, 1.0, 0.5, 0.0, 0.2, 1.0]), 30.0)
    assert ahead[0] == np.inf and ahead[2] == pytest.approx(15.0) and ahead[3] == 0.0
    speed = np.array([0.8, 0.05, 0.8, 0.0, -0.6, -0.3])  # reversing counts as under way
    got = [PLAN_SITUATIONS[k] for k in plan_situations(ahead, speed, 10.0)]
    # 15 s of plan covers 10 s; 6 s of plan ends within them
    assert got == ["covers_under_way", "covers_standing", "covers_under_way", "none", "ends", "covers_under_way"]
    got30 = [PLAN_SITUATIONS[k] for k in plan_situations(ahead, speed, 30.0)]
    assert got30[2] == "ends" and got30[0] == "covers_under_way"
    assert plan_situations(np.array([np.inf]), np.array([STANDING_BELOW_MPS]), 5.0)[0] == 0  # at the bar: moving
    counts = situation_counts(plan_situations(ahead, speed, 30.0))
    assert counts == {"covers_under_way": 2, "covers_standing": 1, "ends": 2, "none": 1}
    split = split_by_situation(np.arange(6.0), plan_situations(ahead, speed, 30.0))
    assert split["covers_under_way"] == pytest.approx((0 + 5) / 2) and split["none"] == 3.0


def _known(batches, seed: int = 1):
    """Each batch as a known-input one: a plan coverage per robot (some full, some partial, some none)."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for b in batches:
        kind = torch.randint(0, 3, b.poses.shape[:2], generator=g)
        coverage = torch.where(kind == 0, 1.0, torch.where(kind == 1, torch.rand(b.poses.shape[:2], generator=g), 0.0))
        out.append(dataclasses.replace(b, plan_coverage=coverage.float()))
    return out


def test_an_evaluation_on_known_inputs_reports_each_models_ade_by_plan_situation():
    batches = _known(synthetic_batches(window_s=WINDOW_S))
    models = {"unicycle": UnicycleForecaster(), "stationary": StationaryForecaster()}
    res = evaluate_batches(models, batches, (5, 30), dataset_id="synthetic", window_s=WINDOW_S)
    coverage = torch.cat([b.plan_coverage for b in batches]).reshape(-1).numpy()
    speed = torch.cat([b.controls[:, :, 0, 0] for b in batches]).reshape(-1).abs().numpy()
    doc = res.to_json()
    for h in (5, 30):
        ahead = np.where(coverage >= 1, np.inf, coverage * WINDOW_S)
        classes = plan_situations(ahead, speed, h)
        assert doc["plan_trajectories"][str(h)] == situation_counts(classes)
        assert sum(doc["plan_trajectories"][str(h)].values()) == res.windows * res.robots
        for name in models:
            traj = res.models[name].metrics[h].trajectory_ade_m
            for k, situation in enumerate(PLAN_SITUATIONS):
                got = doc["models"][name]["ade_by_plan_m"][str(h)][situation]
                mask = classes == k
                assert (got is None) == (not mask.any())
                if mask.any():
                    assert got == pytest.approx(float(traj[mask].mean()))
    text = plan_section(doc, 30)
    assert "What the plans known at the start tell, at 30 s" in text
    counts = doc["plan_trajectories"]["30"]
    assert f"| trajectories | {res.windows * res.robots} | {counts['covers_under_way']} |" in text
    value = doc["models"]["unicycle"]["ade_by_plan_m"]["30"]["ends"]
    assert value is None or f"{value:.3f}" in text


def test_an_evaluation_on_logged_inputs_has_no_plan_split():
    batches = synthetic_batches(window_s=WINDOW_S)
    res = evaluate_batches({"unicycle": UnicycleForecaster()}, batches, (5,), dataset_id="s", window_s=WINDOW_S)
    doc = res.to_json()
    assert res.plan_ahead_s is None and "plan_trajectories" not in doc
    assert "ade_by_plan_m" not in doc["models"]["unicycle"] and plan_section(doc, 5) == ""


def test_the_operators_line_counts_each_situation():
    from pincode.cli.forecast import situation_line

    line = situation_line({"a": "none", "b": "ends", "c": "none", "d": "covers_standing"}, 60)
    assert line.startswith("plan situation over the 60 s: 1 a known plan covers it, standing; 1 their known plan")
    assert "2 no known plan ahead" in line and "under way" not in line.split("(")[0]


def test_the_operators_coverage_line_names_the_robots_with_a_plan_first():
    from pincode.cli.forecast import coverage_line

    coverage = {f"R{i:03d}": 0.0 for i in range(20)} | {"R017": 0.5, "R004": 1.0, "R009": 0.5}
    line = coverage_line(coverage, 60)
    assert line.startswith("plan coverage of the 60 s horizon: R004 100 %, R009 50 %, R017 50 %, R000 0 %, R001 0 %")
    assert line.endswith(", ... (8 more in --json)") and line.count(" %") == 12
    assert coverage_line({"a": 0.25}, 30) == "plan coverage of the 30 s horizon: a 25 %"
