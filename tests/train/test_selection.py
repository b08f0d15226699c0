"""The run's model is the stage that is best at the selection horizon (or the last, by rule)."""

from __future__ import annotations

import math

import pytest

from pincode.core.errors import ConfigError, DataError
from pincode.train.config import TrainConfig
from pincode.train.selection import select_stage


def _stage(name: str, **ade: float) -> dict:
    return {"stage": name, "artifact": f"/runs/{name}/model", "metrics": {f"ade_m@{h[1:]}": v for h, v in ade.items()}}


STAGES = [
    _stage("ae"),
    _stage("cde_60", h60=0.87),
    _stage("curriculum_120", h60=0.91, h120=2.0),
    _stage("curriculum_240", h60=1.03, h240=3.8),
]


def test_best_picks_the_lowest_ade_at_the_horizon_and_says_why():
    chosen = select_stage(STAGES, 60)
    assert (chosen.stage, chosen.artifact, chosen.ade_m) == ("cde_60", "/runs/cde_60/model", 0.87)
    assert list(chosen.ade_by_stage) == ["cde_60", "curriculum_120", "curriculum_240"]  # the autoencoder never competes
    assert "cde_60 0.870" in chosen.reason and "curriculum_240 1.030" in chosen.reason


def test_a_later_stage_wins_when_it_is_better():
    stages = [_stage("cde_60", h60=0.9), _stage("curriculum_120", h60=0.8)]
    assert select_stage(stages, 60).stage == "curriculum_120"


def test_a_tie_keeps_the_earlier_stage():
    stages = [_stage("cde_60", h60=0.9), _stage("curriculum_120", h60=0.9)]
    assert select_stage(stages, 60).stage == "cde_60"


def test_nan_and_missing_metrics_never_win():
    stages = [_stage("cde_60", h60=math.nan), _stage("curriculum_120"), _stage("curriculum_180", h60=2.5)]
    chosen = select_stage(stages, 60)
    assert chosen.stage == "curriculum_180"
    assert chosen.ade_by_stage == {"cde_60": None, "curriculum_120": None, "curriculum_180": 2.5}


def test_without_any_finite_metric_the_last_stage_is_chosen():
    chosen = select_stage([_stage("cde_60", h60=math.inf), _stage("curriculum_120")], 60)
    assert chosen.stage == "curriculum_120" and chosen.ade_m is None and "no stage" in chosen.reason


def test_rule_last_keeps_the_papers_final_stage():
    chosen = select_stage(STAGES, 60, rule="last")
    assert (chosen.stage, chosen.ade_m) == ("curriculum_240", 1.03)


def test_bad_inputs_are_named_errors():
    with pytest.raises(DataError, match="no forecasting stage"):
        select_stage([_stage("ae")], 60)
    with pytest.raises(DataError, match="rule 'first'"):
        select_stage(STAGES, 60, rule="first")


def test_config_validates_the_rule_and_defaults_the_horizon_to_the_cde_stage():
    assert TrainConfig(horizon_s=20).selection_horizon_s == 20
    assert TrainConfig(horizon_s=60, select_horizon_s=10).selection_horizon_s == 10
    with pytest.raises(ConfigError, match="select_stage"):
        TrainConfig(select_stage="worst")
    with pytest.raises(ConfigError, match="select_horizon_s"):
        TrainConfig(horizon_s=60, select_horizon_s=120)


@pytest.mark.parametrize("inputs, expected", [("known", "known_60"), ("logged", "cde_60")])
def test_a_run_folder_selects_among_the_stages_trained_for_its_inputs(tmp_path, inputs, expected):
    """A run trained for known inputs starts its choice from ``known_60``, never the logged ``cde_60`` it was
    fine-tuned from (which reads other inputs), even when that one scored better on its own inputs."""
    import dataclasses
    import json

    from pincode.eval.models import run_selection

    for name, ade in (("cde_60", 0.30), ("known_60", 1.20), ("curriculum_120", 1.25)):
        (tmp_path / name).mkdir()
        doc = {"stage": name, "metrics": {"ade_m@60": ade}}
        (tmp_path / name / "metrics.json").write_text(json.dumps(doc))
    config = dataclasses.replace(TrainConfig(), inputs=inputs, curriculum_horizons_s=(120,))
    assert run_selection(tmp_path, config) == tmp_path / expected / "model"
