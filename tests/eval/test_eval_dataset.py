"""``evaluate`` on a dataset folder, model discovery and naming, and ``train_baseline`` through the shared loop."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch
from eval_fleet import synthetic_batches, write_fake_dataset

from pincode.baselines.artifact import save_baseline
from pincode.baselines.config import BaselineConfig
from pincode.baselines.registry import analytic_baseline, build_learned
from pincode.baselines.spec import NetSpec
from pincode.core.errors import DataError
from pincode.eval.config import EvalConfig
from pincode.eval.evaluate import evaluate
from pincode.eval.models import discover, load_models, name_candidates
from pincode.model.config import ModelConfig
from pincode.train.baselines import BaselineTraining, train_baseline
from pincode.train.config import Schedule, TrainConfig


@pytest.fixture
def dataset(tmp_path):
    return write_fake_dataset(
        tmp_path / "ds", synthetic_batches(n_windows=16, seed=1), synthetic_batches(n_windows=10, seed=2)
    )


def test_evaluate_reads_the_dataset_and_refuses_long_horizons(dataset):
    models = {n: analytic_baseline(n) for n in ("unicycle", "constant_velocity")}
    res = evaluate(models, dataset, (5, 10, 30))
    assert (res.dataset, res.split, res.windows, res.robots) == ("fake-ds", "val", 10, 3)
    assert res.models["unicycle"].metrics[30].ade_m < res.models["constant_velocity"].metrics[30].ade_m
    with pytest.raises(DataError, match="horizon\\(s\\) 60 s are longer than the dataset's 30 s windows"):
        evaluate(models, dataset, (5, 60))
    assert evaluate(models, dataset, (5,), split="train").windows == 16
    strided = evaluate(models, dataset, (5,), split="train", config=EvalConfig(stride=3, examples=0))
    assert strided.windows == 6  # windows 0, 3, ..., 15


def test_train_baseline_uses_the_shared_loop_and_writes_a_loadable_artifact(dataset, tmp_path):
    config = BaselineTraining(
        model=ModelConfig(field_hidden=16, field_hidden_layers=1, ae_hidden=8, ae_layers=2),
        train=TrainConfig(
            cde=Schedule(batch_size=4, epochs=1, max_steps=3), eval_every=3, horizon_s=10, eval_windows=4
        ),
        learned=BaselineConfig(layers=1, tcn_layers=2),
    )
    summary = train_baseline("gru", dataset, config, tmp_path / "baselines")
    assert summary["steps"] == 3 and "ade_m@10" in summary["metrics"]
    assert abs(summary["params"] - summary["target_params"]) <= 0.05 * summary["target_params"]
    meta = json.loads((tmp_path / "baselines" / "gru" / "model" / "config.json").read_text())
    assert meta["trained"]["dataset"] == "fake-ds" and meta["trained"]["horizon_s"] == 10
    models, aliases, info = load_models(tmp_path / "baselines")
    assert list(models) == ["gru"] and aliases == {}
    assert evaluate(models, dataset, (5, 10)).models["gru"].params == summary["params"]
    # the logged validation ADE is on PINCoDE's validation subset (a seeded draw), not on the first windows
    from pincode.data.loader import open_dataset
    from pincode.train.metrics import ade_by_horizon
    from pincode.train.stages import validation_batches

    assert config.train is not None
    shared = ade_by_horizon(models["gru"].forecast, validation_batches(open_dataset(dataset), 10, config.train), [10])
    assert summary["metrics"]["ade_m@10"] == pytest.approx(shared[10], rel=1e-5)


def _pincode_artifact(folder, stage, seed, **model):
    from pincode.model.artifact import save_artifact
    from pincode.model.pincode_model import PINCoDE

    torch.manual_seed(seed)
    m = PINCoDE(
        ModelConfig(ae_hidden=8, ae_layers=2, field_hidden=8, field_hidden_layers=1, n_robots=3, **model),
        {"x_mean": 0.0, "y_mean": 0.0, "pos_std": 10.0, "v_std": 1.0, "omega_std": 0.2},
    )
    return save_artifact(m, folder, extra={"stage": stage})


def test_a_training_tree_is_discovered_named_and_deduplicated(tmp_path, dataset):
    out = tmp_path / "runs"
    _pincode_artifact(out / "main" / "ae" / "model", "ae", 0)
    _pincode_artifact(out / "main" / "cde_60" / "model", "cde_60", 1)
    _pincode_artifact(out / "main" / "curriculum_120" / "model", "curriculum_120", 2)
    _pincode_artifact(out / "main" / "model", "curriculum_120", 2)  # copy of the last stage
    _pincode_artifact(out / "ablation" / "cde_60" / "model", "cde_60", 3, w_uni=0.0, w_acc=0.0)
    save_baseline(build_learned(NetSpec(name="tcn", width=4)), out / "baselines" / "tcn" / "model")
    named = name_candidates(discover(out))
    assert sorted(named) == ["pincode_no_physics", "pincode_per_robot", "pincode_per_robot@cde_60", "tcn"]
    assert named["pincode_per_robot"].stage == "curriculum_120"
    models, aliases, info = load_models(out, layout="per_robot")
    assert aliases == {"pincode": "pincode_per_robot"}
    assert info["pincode_per_robot@cde_60"]["stage"] == "cde_60"
    doc = evaluate({**models, "unicycle": analytic_baseline("unicycle")}, dataset, (5, 30), aliases=aliases).to_json()
    assert doc["models"]["pincode"]["alias_of"] == "pincode_per_robot"
    assert doc["models"]["pincode_per_robot"]["params"] == models["pincode_per_robot"].n_parameters("vector_field")


def test_a_folder_without_artifacts_is_a_clear_error(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no model artifact"):
        discover(tmp_path / "empty")
    with pytest.raises(DataError, match="does not exist"):
        discover(tmp_path / "nope")


def test_a_run_folder_names_the_stage_it_selected_pincode(tmp_path, dataset):
    """The stage the run registers (best validation ADE at the selection horizon) is ``pincode``, not the last."""
    run = tmp_path / "run"
    _pincode_artifact(run / "ae" / "model", "ae", 0)
    for i, (stage, ade) in enumerate((("cde_60", 0.87), ("curriculum_120", 0.91), ("curriculum_240", 1.03))):
        folder = _pincode_artifact(run / stage / "model", stage, i + 1)
        (folder.parent / "metrics.json").write_text(json.dumps({"stage": stage, "metrics": {"ade_m@60": ade}}))
    train = TrainConfig(horizon_s=60, curriculum_horizons_s=(120, 240), select_stage="best", select_horizon_s=60)
    models, aliases, info = load_models(run, layout="per_robot", train_config=train)
    assert aliases == {"pincode": "pincode_per_robot"}
    assert info["pincode_per_robot"]["stage"] == "cde_60"
    assert {info[n]["stage"] for n in ("pincode_per_robot@curriculum_120", "pincode_per_robot@curriculum_240")} == {
        "curriculum_120",
        "curriculum_240",
    }
    # without the profile's rule the longest-trained stage keeps the plain name (a tree of many runs)
    _, _, plain = load_models(run, layout="per_robot")
    assert plain["pincode_per_robot"]["stage"] == "curriculum_240"
    last = dataclasses.replace(train, select_stage="last")
    assert load_models(run, layout="per_robot", train_config=last)[2]["pincode_per_robot"]["stage"] == "curriculum_240"


def test_learned_baselines_are_scored_only_up_to_their_training_horizon(dataset):
    model = build_learned(NetSpec(name="transformer", width=8, heads=2))
    model.trained_horizon_s = 5
    doc = evaluate({"transformer": model, "unicycle": analytic_baseline("unicycle")}, dataset, (5, 30)).to_json()
    assert list(doc["models"]["transformer"]["ade_m"]) == ["5"]
    assert list(doc["models"]["unicycle"]["ade_m"]) == ["5", "30"]


def test_of_two_stages_of_one_name_the_one_trained_on_the_evaluations_inputs_keeps_it(tmp_path):
    """``known_60`` beside the ``cde_60`` it was fine-tuned from (same name, same horizon): under known
    controls the known stage is named plainly, under logged ones the logged stage; without inputs the
    tie falls to the folder order, as before."""
    from pincode.eval.models import Candidate

    def cand(stage: str, inputs: str) -> Candidate:
        folder = tmp_path / stage / "model"
        return Candidate(folder, "pincode", "pincode_per_robot", stage, 60, stage, {"trained_inputs": inputs})

    cands = [cand("cde_60", "logged"), cand("known_60", "known")]
    assert name_candidates(cands, inputs="known")["pincode_per_robot"].stage == "known_60"
    assert name_candidates(cands, inputs="known")["pincode_per_robot@cde_60"].stage == "cde_60"
    assert name_candidates(cands, inputs="logged")["pincode_per_robot"].stage == "cde_60"
    assert name_candidates(list(reversed(cands)), inputs="logged")["pincode_per_robot"].stage == "cde_60"
