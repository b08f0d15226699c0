"""The retrain report (``pincode.report.evaluation_report``) and the gate's judgement from evaluation JSONs
(``pincode.registry.gates.judge``): pure functions, no Prefect, no registry."""

import json

from pincode.registry.gates import GateConfig, champion_report, judge
from pincode.report.evaluation_report import ade_table, markdown_report, version_tags


def _doc(ade, uni=1.0, name="pincode", dataset="ds1", cal=None):
    models = {name: {"ade_m": {"60": ade}}, "unicycle": {"ade_m": {"60": uni}}}
    if cal is not None:
        models["calibrated_unicycle_per_robot"] = {"ade_m": {"60": cal}}
    return {"dataset": dataset, "split": "test", "windows": 4, "horizons_s": [60], "models": models}


def test_tags_and_report_carry_the_test_split_the_calibrated_unicycles_and_the_intervals():
    doc = {
        "dataset": "ds1",
        "split": "test",
        "split_days": ["2026-01-10", "2026-01-11"],
        "windows": 4,
        "horizons_s": [60],
        "uncertainty": {
            "method": "paired block bootstrap",
            "blocks": "hour",
            "n_blocks": 48,
            "draws": 1000,
            "level": 0.95,
            "reference": "unicycle",
        },
        "models": {
            "pincode": {
                "ade_m": {"60": 0.8},
                "ade_ci_m": {"60": [0.7, 0.9]},
                "ratio_to_reference": {"60": 0.8},
                "alias_of": "pincode_per_robot",
            },
            "pincode_per_robot": {"ade_m": {"60": 0.8}, "ade_ci_m": {"60": [0.7, 0.9]}},
            "unicycle": {"ade_m": {"60": 1.0}, "ade_ci_m": {"60": [0.85, 1.15]}},
            "calibrated_unicycle_per_robot": {"ade_m": {"60": 0.9}, "ade_ci_m": {"60": [0.8, 1.0]}},
        },
    }
    tags = version_tags(doc, None)
    assert tags["split"] == "test" and tags["split_days"] == "2026-01-10,2026-01-11"
    assert tags["calibrated_unicycle_per_robot_ade_m.60s"] == "0.9"
    assert tags["ade_m_ci.60s"] == "0.7000,0.9000" and tags["ratio_to_unicycle.60s"] == "0.8"
    md = markdown_report(
        "2026-01", doc, None, {"verdict": "promote", "version": "1", "reason": "r", "champion": "1"}, None
    )
    assert "`test` split (days 2026-01-10, 2026-01-11" in md
    assert "| pincode_per_robot | 0.800 [0.700, 0.900] |" in md and "48 hour blocks" in md


def test_judge_promotes_a_first_challenger_below_the_unicycle_and_tags_the_thresholds():
    evidence, decision, tags = judge(_doc(0.5), GateConfig(horizon_s=60, unicycle_margin=0.1))
    assert decision.promote and evidence.challenger_ade_m == 0.5 and evidence.unicycle_ade_m == 1.0
    assert tags["gate.verdict"] == "promote" and tags["gate.unicycle_margin"] == "0.1"
    assert tags["gate.horizon_s"] == "60" and tags["gate.split"] == "test" and tags["gate.reference"] == "unicycle"


def test_judge_compares_the_champion_re_evaluated_on_the_same_windows(tmp_path):
    path = tmp_path / "champ.json"
    path.write_text(json.dumps(_doc(0.4, name="champion")))
    champion = {"version": "3", "json": str(path), "dataset_id": "ds1"}
    assert champion_report(champion)["models"]["champion"]["ade_m"]["60"] == 0.4
    evidence, decision, _ = judge(_doc(0.45), GateConfig(horizon_s=60), champion)
    assert not decision.promote and evidence.champion_ade_m == 0.4 and "champion" in decision.reason
    _, better, _ = judge(_doc(0.3), GateConfig(horizon_s=60), champion)
    assert better.promote
    _, other_windows, _ = judge(_doc(0.3), GateConfig(horizon_s=60), {**champion, "dataset_id": "ds0"})
    assert not other_windows.promote


def test_judge_fails_closed_and_names_a_failed_re_evaluation_and_the_calibrated_reference():
    broken = {"version": "2", "json": None, "dataset_id": None, "error": "DataError: weights do not fit"}
    assert champion_report(broken) is None and champion_report(None) is None
    _, decision, tags = judge(_doc(0.1), GateConfig(horizon_s=60), broken)
    assert not decision.promote and decision.reason.endswith("(re-evaluation failed: DataError: weights do not fit)")
    assert tags["gate.verdict"] == "reject"
    evidence, cal, tags = judge(_doc(0.85, cal=0.8), GateConfig(horizon_s=60, reference="calibrated_unicycle"))
    assert not cal.promote and evidence.reference == "calibrated_unicycle_per_robot" and evidence.unicycle_ade_m == 0.8
    assert tags["gate.reference"] == "calibrated_unicycle_per_robot"
    _, missing, _ = judge({"dataset": "ds1", "models": {}}, GateConfig(horizon_s=60))
    assert not missing.promote and "missing" in missing.reason


def test_ade_table_adds_the_champion_row_and_leaves_aliases_out(tmp_path):
    path = tmp_path / "champ.json"
    path.write_text(json.dumps(_doc(0.4, name="champion")))
    doc = _doc(0.5)
    doc["models"]["pincode_alias"] = {"ade_m": {"60": 0.5}, "alias_of": "pincode"}
    hs, rows = ade_table(doc, {"version": "7", "json": str(path)})
    assert hs == [60] and set(rows) == {"pincode", "unicycle", "champion v7"} and rows["champion v7"]["60"] == 0.4
    md = markdown_report(
        None,
        doc,
        None,
        {"verdict": "reject", "version": "8", "reason": "why", "champion": None},
        "http://mlflow/#/runs/1",
        selection="lowest validation ADE",
    )
    assert md.startswith("# Monthly retrain\n") and "**Verdict: reject** for version 8: why" in md
    assert "Champion now: version none." in md and "Model of this run: lowest validation ADE." in md
    assert "[http://mlflow/#/runs/1](http://mlflow/#/runs/1)" in md


def _health(previous=None, drift_robots=()):
    return {
        "month": "2026-01",
        "dataset_path": "data/datasets/ds1",
        "lake": {
            "start": "2026-01-01",
            "end": "2026-01-31",
            "max_gap_s": 5.0,
            "days": 2,
            "rows_in": 24,
            "rows_kept": 21,
            "rows_duplicate": 1,
            "rows_quarantined": 2,
            "quarantined_fraction": 2 / 24,
            "quarantined_by_rule": {"not_finite": 1, "v_above_limit": 1},
            "gaps": 2,
            "gap_s": 28.0,
            "robots_seen": 2,
            "min_coverage": 0.25,
            "robots": [
                {"robot_id": "r1", "records": 16, "days": 2, "gaps": 0, "gap_s": 0.0, "coverage": 0.5},
                {"robot_id": "r2", "records": 5, "days": 1, "gaps": 2, "gap_s": 28.0, "coverage": 0.25},
            ],
        },
        "calibration_drift": {
            "previous": previous,
            "note": None if previous else "no previous month",
            "max_abs": {"v_scale": 0.1 if previous else None, "omega_scale": None, "gyro_bias_radps": None},
            "robots": list(drift_robots),
        },
    }


def test_the_retrain_report_has_a_data_health_table():
    decision = {"verdict": "promote", "version": "1", "reason": "r", "champion": "1"}
    without = markdown_report("2026-01", _doc(0.5), None, decision, None)
    assert "Data health" not in without
    md = markdown_report("2026-01", _doc(0.5), None, decision, "http://mlflow/#/runs/1", health=_health())
    assert "\n## Data health\n\n| figure | value |\n| --- | --- |\n" in md
    assert "| rows in | 24 |" in md and "| rows kept | 21 |" in md and "| duplicates dropped | 1 |" in md
    assert "| rows quarantined | 2 (8.33%): not_finite 1, v_above_limit 1 |" in md
    assert "| gaps > 5 s | 2 (28 s in all) |" in md and "| robots seen | 2 |" in md
    assert "| lowest robot coverage | 25.0% |" in md and "| calibration drift | no previous month |" in md
    assert "| robot r2 | coverage 25.0%, 2 gaps (28 s), 1 days |" in md
    assert md.index("## Data health") < md.index("MLflow run:")
    drifted = _health(
        "data/datasets/ds0",
        [{"robot_id": "r1", "v_scale": 0.1, "omega_scale": -0.02, "gyro_bias_radps": 0.001}],
    )
    md = markdown_report("2026-01", _doc(0.5), None, decision, None, health=drifted)
    assert "| calibration drift (largest change) | v_scale 0.1000 against ds0 |" in md
    assert "drift v +0.1000, omega -0.0200, bias +0.0010 rad/s" in md
