"""The ADE gate as a pure function: every case of issue 7, fail-closed on bad evidence."""

import math

import pytest

from pincode.core.errors import ConfigError
from pincode.registry.gates import GateConfig, GateEvidence, ade_at, decide

CFG = GateConfig(horizon_s=60, max_ade_m=2.0, unicycle_margin=0.1, champion_margin=0.05)


def ev(ade, uni=1.5, champ_version=None, champ_ade=None, champ_ds="d1", ds="d1"):
    return GateEvidence(
        dataset_id=ds,
        challenger_ade_m=ade,
        unicycle_ade_m=uni,
        champion_version=champ_version,
        champion_ade_m=champ_ade,
        champion_dataset_id=champ_ds,
    )


def test_first_run_without_champion_promotes_when_absolute_and_unicycle_pass():
    d = decide(ev(0.5), CFG)
    assert d.verdict == "promote" and d.promote
    assert "first champion" in d.reason
    assert d.checks == {"absolute": True, "unicycle": True}


def test_first_run_rejected_above_absolute_limit():
    d = decide(ev(2.5, uni=10.0), CFG)
    assert d.verdict == "reject" and "limit" in d.reason and d.checks["absolute"] is False


def test_unicycle_margin_is_enforced():
    # 1.4 < 1.5 but not below 1.5 * 0.9 = 1.35
    d = decide(ev(1.4, uni=1.5), CFG)
    assert d.verdict == "reject" and "unicycle" in d.reason and d.checks["unicycle"] is False
    assert decide(ev(1.34, uni=1.5), CFG).verdict == "promote"


def test_better_than_champion_promotes():
    d = decide(ev(0.5, champ_version="3", champ_ade=0.6), CFG)
    assert d.verdict == "promote" and "v3" in d.reason and d.checks["champion"] is True


def test_worse_than_champion_rejects():
    d = decide(ev(0.7, champ_version="3", champ_ade=0.6), CFG)
    assert d.verdict == "reject" and "champion v3" in d.reason and d.checks["champion"] is False


def test_champion_margin_is_enforced():
    # 0.58 < 0.6 but not below 0.6 * 0.95 = 0.57
    assert decide(ev(0.58, champ_version="3", champ_ade=0.6), CFG).verdict == "reject"
    assert decide(ev(0.56, champ_version="3", champ_ade=0.6), CFG).verdict == "promote"


@pytest.mark.parametrize("ade,uni,champ", [(0.6, 1.5, 0.6), (1.0, 1.0, None), (2.0, 5.0, None)])
def test_ties_fail_even_with_zero_margins(ade, uni, champ):
    cfg = GateConfig(horizon_s=60, max_ade_m=2.0, unicycle_margin=0.0, champion_margin=0.0)
    d = decide(ev(ade, uni=uni, champ_version="1" if champ else None, champ_ade=champ), cfg)
    assert d.verdict == "reject"


@pytest.mark.parametrize("bad", [math.nan, math.inf, -0.1, None, "0.3", True])
def test_bad_challenger_number_fails_closed(bad):
    d = decide(ev(bad), CFG)
    assert d.verdict == "reject" and d.reason.startswith("fail closed") and "challenger" in d.reason


@pytest.mark.parametrize("bad", [math.nan, None])
def test_bad_unicycle_number_fails_closed(bad):
    d = decide(ev(0.3, uni=bad), CFG)
    assert d.verdict == "reject" and "unicycle" in d.reason


@pytest.mark.parametrize("bad", [math.nan, None])
def test_champion_without_a_usable_reevaluation_fails_closed(bad):
    d = decide(ev(0.1, champ_version="2", champ_ade=bad), CFG)
    assert d.verdict == "reject" and "champion v2" in d.reason


def test_champion_evaluated_on_other_windows_fails_closed():
    d = decide(ev(0.1, champ_version="2", champ_ade=5.0, champ_ds="old-month"), CFG)
    assert d.verdict == "reject" and "old-month" in d.reason


def test_tags_carry_verdict_reason_and_checks():
    tags = decide(ev(0.5, champ_version="3", champ_ade=0.6), CFG).tags()
    assert tags["gate.verdict"] == "promote" and tags["gate.check.champion"] == "true"
    assert tags["gate.reason"]


def test_ade_at_reads_design_json_and_tolerates_gaps():
    rep = {"models": {"pincode": {"ade_m": {"60": 0.42, "5": None, "10": "x"}}}}
    assert ade_at(rep, "pincode", 60) == pytest.approx(0.42)
    assert ade_at(rep, "pincode", 5) is None
    assert math.isnan(ade_at(rep, "pincode", 10))
    assert ade_at(rep, "unicycle", 60) is None
    assert ade_at({}, "pincode", 60) is None


@pytest.mark.parametrize(
    "kw",
    [
        {"horizon_s": 0},
        {"max_ade_m": math.nan},
        {"max_ade_m": -1.0},
        {"unicycle_margin": 1.0},
        {"unicycle_margin": math.inf},
        {"unicycle_margin": -0.01},
        {"unicycle_margin": -100.0},
        {"champion_margin": -0.1},
    ],
)
def test_config_validation_names_the_field(kw):
    with pytest.raises(ConfigError) as err:
        GateConfig(**kw)
    assert list(kw)[0] in str(err.value)


def test_a_zero_margin_is_strict_at_the_bar():
    cfg = GateConfig(horizon_s=60, max_ade_m=10.0, unicycle_margin=0.0)
    assert decide(ev(1.49, uni=1.5), cfg).verdict == "promote"
    assert decide(ev(1.5, uni=1.5), cfg).verdict == "reject"


def test_the_production_profile_gates_for_real():
    from pincode.core.config import load_section
    from pincode.eval.config import EvalConfig

    cfg = load_section("production", "gates", GateConfig)
    assert cfg.unicycle_margin >= 0.05 and cfg.champion_margin > 0 and cfg.reference == "strongest_unicycle"
    # the production gate judges deployable figures (known inputs): its bar is below standing still
    assert load_section("production", "evaluate", EvalConfig).controls == "known"
    assert cfg.max_ade_m <= 3.0  # from the data: the stationary baseline's 3.46 m at 60 s on the demo test days
    assert decide(ev(0.96, uni=1.0), cfg).verdict == "reject"  # 4 % better is not enough


def test_calibrated_reference_takes_the_stronger_calibrated_row_and_fails_closed_without_one():
    from pincode.registry.gates import reference_ade

    report = {
        "models": {
            "unicycle": {"ade_m": {"60": 1.0}},
            "calibrated_unicycle": {"ade_m": {"60": 0.92}},
            "calibrated_unicycle_per_robot": {"ade_m": {"60": 0.85}},
        }
    }
    cal = GateConfig(horizon_s=60, max_ade_m=2.0, unicycle_margin=0.05, reference="calibrated_unicycle")
    assert reference_ade(report, cal) == ("calibrated_unicycle_per_robot", 0.85)
    assert reference_ade(report, CFG) == ("unicycle", 1.0)
    # 0.85 beats the raw unicycle by 15 % but not the per-robot calibration by 5 %
    name, ade = reference_ade(report, cal)
    d = decide(GateEvidence("d1", 0.84, ade, reference=name), cal)
    assert d.verdict == "reject" and "calibrated_unicycle_per_robot" in d.reason
    assert decide(GateEvidence("d1", 0.80, ade, reference=name), cal).verdict == "promote"
    del report["models"]["calibrated_unicycle"], report["models"]["calibrated_unicycle_per_robot"]
    name, ade = reference_ade(report, cal)
    d = decide(GateEvidence("d1", 0.5, ade, reference=name), cal)
    assert ade is None and d.verdict == "reject" and "calibrated_unicycle ADE@60s is missing" in d.reason
    with pytest.raises(ConfigError, match="gates.reference"):
        GateConfig(reference="kalman")


def test_the_strongest_unicycle_reference_takes_the_lowest_of_all_three():
    from pincode.registry.gates import reference_ade

    report = {
        "models": {
            "unicycle": {"ade_m": {"60": 1.09}},
            "calibrated_unicycle": {"ade_m": {"60": 1.16}},
            "calibrated_unicycle_per_robot": {"ade_m": {"60": 1.22}},
        }
    }
    cfg = GateConfig(reference="strongest_unicycle")
    assert reference_ade(report, cfg) == ("unicycle", 1.09)
    assert reference_ade(report, GateConfig(reference="calibrated_unicycle")) == ("calibrated_unicycle", 1.16)
    assert reference_ade({"models": {}}, cfg) == ("strongest_unicycle", None)  # fails closed
