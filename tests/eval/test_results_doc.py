"""docs/results.md: the tables render from a synthetic evaluation JSON (values, intervals, '-', the
strongest baseline, significance marks, no-interval docs, Table III) and sections are replaced alone."""

from __future__ import annotations

import re

import pytest

from pincode.core.errors import DataError
from pincode.report.results_doc import (
    MARK,
    PAPER,
    PaperFigures,
    render_results,
    section_name,
    strongest_baseline,
    write_results,
)

HORIZONS = (5, 10, 60, 120, 180, 240)
TABLE_HEADINGS = ("### Table I", "### Table II", "### Curriculum", "### Moving and standing robots at 60 s")


def _model(
    ade: dict[int, float], *, params=None, info=None, ci=0.05, ratio=None, significant=None, diff_ci=None, moving=40
):
    """One model entry of the evaluation JSON; ``ci`` (half-width [m]) None leaves the intervals out."""
    hs = [str(h) for h in ade]
    entry = {
        "ade_m": {str(h): v for h, v in ade.items()},
        "fde_m": {str(h): 2 * v for h, v in ade.items()},
        "heading_rad": {h: 0.1 for h in hs},
        "ade_moving_m": {str(h): 1.5 * v for h, v in ade.items()},
        "ade_standing_m": {str(h): 0.5 * v for h, v in ade.items()},
        "moving_trajectories": {h: moving for h in hs},
        "trajectory_ade_m": {h: {"p50": 0.1, "p90": 0.2, "p99": 0.3, "max": 0.4} for h in hs},
        "params": params,
        "seconds": 0.5,
        "info": info or {},
    }
    if ci is not None:
        entry["ade_ci_m"] = {str(h): [v - ci, v + ci] for h, v in ade.items()}
    if ratio is not None:
        entry["ratio_to_reference"] = {str(h): r for h, r in ratio.items()}
        entry["ratio_to_reference_ci"] = {str(h): [r - 0.02, r + 0.02] for h, r in ratio.items()}
        entry["significant_vs_reference"] = {str(h): bool(s) for h, s in (significant or {}).items()}
        entry["diff_to_reference_ci_m"] = {str(h): list(d) for h, d in (diff_ci or {}).items()}
    return entry


def make_doc(*, intervals: bool = True, fleet: bool = False, tcn_60: float = 0.84) -> dict:
    """An evaluation JSON (DESIGN §6 layout) for PINCoDE, its stages and ablations and every baseline.

    ``unicycle`` is the reference; ``pincode_per_robot`` (aliased ``pincode``) is significantly better
    than it at 60 s, ``calibrated_unicycle`` is not; ``transformer`` and ``gru`` were trained to 60 s
    only, so they lack 120 to 240 s; ``tcn`` has ``tcn_60`` at 60 s.
    """
    ci = 0.05 if intervals else None

    def ade(*values):
        return dict(zip(HORIZONS, values))

    uni = ade(0.30, 0.40, 1.00, 2.50, 4.80, 7.50)
    chosen = ade(0.20, 0.25, 0.70, 1.20, 1.80, 2.50)
    models = {
        "pincode_per_robot": _model(
            chosen,
            params=1_100_000,
            ci=ci,
            info={"stage": "curriculum_240", "layout": "per_robot"},
            ratio={60: 0.70, 240: 0.33},
            significant={60: True, 240: True},
            diff_ci={60: (-0.35, -0.25), 240: (-5.2, -4.8)},
        ),
        "pincode_per_robot@cde_60": _model(
            ade(0.19, 0.24, 0.68, 1.9, 3.5, 5.1),
            params=1_100_000,
            ci=ci,
            info={"stage": "cde_60", "layout": "per_robot"},
            ratio={60: 0.68},
            significant={60: True},
        ),
        "unicycle": _model(uni, ci=ci),
        "calibrated_unicycle": _model(
            ade(0.29, 0.39, 0.98, 2.4, 4.6, 7.2),
            ci=ci,
            ratio={60: 0.98},
            significant={60: False},
            diff_ci={60: (-0.05, 0.01)},
        ),
        "constant_velocity": _model(
            ade(0.5, 0.9, 5.0, 9.0, 13.0, 17.0), ci=ci, ratio={60: 5.0}, significant={60: True}
        ),
        "gru": _model(ade(0.29, 0.39, 1.22), params=1_200_000, ci=ci, ratio={60: 1.22}, significant={60: True}),
        "tcn": _model(
            ade(0.22, 0.27, tcn_60, 1.5, 2.4, 3.3), params=1_500_000, ci=ci, ratio={60: tcn_60}, significant={60: True}
        ),
        "transformer": _model({60: 1.33}, params=1_400_000, ci=ci),
        "pincode_joint": _model(
            ade(0.21, 0.26, 0.75, 1.3, 2.0, 2.9),
            params=2_000_000,
            ci=ci,
            info={"stage": "curriculum_240", "layout": "joint"},
        ),
        "pincode_no_physics": _model(ade(0.21, 0.30, 0.93, 1.6, 2.5, 3.6), params=1_100_000, ci=ci),
        "node_no_controls": _model(ade(0.55, 1.22, 7.29, 9.0, 11.0, 13.0), params=1_100_000, ci=ci),
        "unicycle_true_controls": _model(ade(0.01, 0.02, 0.05, 0.1, 0.15, 0.2), ci=ci),
    }
    if not intervals:
        for entry in models.values():
            for key in (
                "ratio_to_reference",
                "ratio_to_reference_ci",
                "significant_vs_reference",
                "diff_to_reference_ci_m",
            ):
                entry.pop(key, None)
    models = {"pincode": dict(models["pincode_per_robot"], alias_of="pincode_per_robot"), **models}
    doc = {
        "dataset": "ds-synthetic",
        "split": "test",
        "split_days": ["2026-01-10", "2026-01-11"],
        "windows": 12,
        "robots": 10,
        "trajectories": 120,
        "horizons_s": list(HORIZONS),
        "dt_s": 1.0,
        "moving_threshold_m": 0.5,
        "models": models,
    }
    if intervals:
        doc["uncertainty"] = {
            "method": "paired block bootstrap",
            "blocks": "hour",
            "n_blocks": 6,
            "draws": 1000,
            "level": 0.95,
            "reference": "unicycle",
        }
    if fleet:
        fh = (5, 10, 60)
        doc["fleet"] = {
            "dataset": "ds-fleet",
            "split": "test",
            "windows": 4,
            "robots": 100,
            "horizons_s": list(fh),
            "moving_fraction": {"5": 0.2, "10": 0.3, "60": 0.45},
            "group_size": 0,
            "groups_per_window": 0,
            "plan_coverage": {},
            "planned": {},
            "models": {
                "pincode_per_robot": _model(dict(zip(fh, (0.123, 0.16, 0.541))), ci=None),
                "pincode_per_robot_finetuned": _model(dict(zip(fh, (0.111, 0.15, 0.462))), ci=None),
                "unicycle": _model(dict(zip(fh, (0.2, 0.3, 0.9))), ci=None),
            },
        }
    return doc


def _render(doc: dict, profile: str = "demo") -> str:
    return render_results(
        doc,
        profile=profile,
        command="pincode evaluate --profile demo --tables docs/results.md",
        machine="Test CPU, 2 cores",
    )


def _row(md: str, heading: str, label: str) -> list[str]:
    """The cells of the row starting with ``label`` in the table under ``heading``."""
    part = md.split(heading, 1)[1].split("\n### ", 1)[0]
    for line in part.splitlines():
        if line.startswith(f"| {label} "):
            return [c.strip() for c in line.strip().strip("|").split("|")]
    raise AssertionError(f"no row {label!r} under {heading!r}:\n{part}")


def _header(md: str, heading: str) -> list[str]:
    part = md.split(heading, 1)[1]
    line = next(ln for ln in part.splitlines() if ln.startswith("| "))
    return [c.strip() for c in line.strip().strip("|").split("|")]


def test_every_table_heading_and_the_run_description_are_present():
    md = _render(make_doc())
    assert md.startswith("## demo profile: the paper's protocol (logged future odometry)\n")
    assert "- Controls: logged" in md
    for heading in TABLE_HEADINGS:
        assert heading in md, heading
    assert "### Table III" not in md  # no fleet key
    assert "```sh\npincode evaluate --profile demo --tables docs/results.md\n```" in md
    assert "Test CPU, 2 cores" in md
    assert "`ds-synthetic`" in md and "split `test`" in md and "2026-01-10, 2026-01-11" in md
    assert "12 x 10 robots" in md
    assert "95% paired block bootstrap over 6 hour blocks (1000 draws)" in md


def test_table1_cells_show_value_and_interval_and_dash_for_missing_horizons():
    md = _render(make_doc())
    header = _header(md, "### Table I")
    assert header[:4] == ["model", "ADE 5 s", "ADE 10 s", "ADE 60 s"]
    row = _row(md, "### Table I", "`unicycle`")
    assert row[1:4] == ["0.300 [0.250, 0.350]", "0.400 [0.350, 0.450]", "1.000 [0.950, 1.050]"]
    assert row[4] == "1.00x (reference)"
    transformer = _row(md, "### Table I", "`transformer`")
    assert transformer[1:3] == ["-", "-"] and transformer[3] == "1.330 [1.280, 1.380]"
    assert transformer[5] == "1.40M"
    # the paper's figures beside: Table I's 1.33 m and 1.33 / 0.98
    assert transformer[6:9] == ["1.33", "1.36x", "1.4M"]
    chosen = _row(md, "### Table I", "`pincode` (= `pincode_per_robot`), stage `curriculum_240`")
    assert chosen[3] == "0.700 [0.650, 0.750]"
    assert chosen[6:8] == ["0.77", "0.79x"]  # 0.77 / 0.98


def test_table1_row_order_pincode_calibrated_unicycle_cv_learned_then_other_pincode():
    md = _render(make_doc())
    part = md.split("### Table I", 1)[1].split("\n\n", 2)[1]
    labels = [ln.split("|")[1].strip() for ln in part.splitlines()[2:] if ln.startswith("| ")]
    names = [re.match(r"`([^`]+)`", lb).group(1) for lb in labels]
    assert names == [
        "pincode",
        "calibrated_unicycle",
        "unicycle",
        "constant_velocity",
        "gru",
        "tcn",
        "transformer",
        "pincode_per_robot@cde_60",
        "pincode_joint",
        "pincode_no_physics",
        "node_no_controls",
        "unicycle_true_controls",
    ]  # the alias's target is the pincode row, not repeated


def test_significance_mark_only_where_the_json_says_significant():
    md = _render(make_doc())
    marked = {"pincode", "constant_velocity", "gru", "tcn", "pincode_per_robot@cde_60"}
    for name in (
        "pincode",
        "calibrated_unicycle",
        "unicycle",
        "constant_velocity",
        "gru",
        "tcn",
        "transformer",
        "pincode_per_robot@cde_60",
        "pincode_joint",
        "pincode_no_physics",
    ):
        cell = (
            next(ln for ln in md.split("### Table I", 1)[1].splitlines() if ln.startswith(f"| `{name}`"))
            .split("|")[5]
            .strip()
        )
        assert cell.endswith(f" {MARK}") == (name in marked), (name, cell)
    assert _row(md, "### Table I", "`calibrated_unicycle`")[4] == "0.98x [0.96, 1.00]"
    assert _row(md, "### Table I", "`gru`")[4] == f"1.22x [1.20, 1.24] {MARK}"


def test_strongest_baseline_line_names_the_right_model():
    doc = make_doc()
    assert strongest_baseline(doc, 60) == "tcn"  # unicycle_true_controls (0.05 m) is a diagnostic
    md = _render(doc)
    line = next(ln for ln in md.splitlines() if ln.startswith("Strongest baseline at 60 s"))
    assert "`tcn` (0.840 [0.790, 0.890] m)" in line
    assert "`pincode` (0.700 [0.650, 0.750] m) beats it" in line
    assert "the paired interval against `tcn` was not computed" in line
    assert "do not overlap: significantly better (conservative)" in line
    # the tcn worse than the calibrated unicycle: the unicycles are baselines too
    doc = make_doc(tcn_60=1.50)
    assert strongest_baseline(doc, 60) == "calibrated_unicycle"


def test_strongest_baseline_uses_the_paired_difference_when_it_is_the_reference():
    doc = make_doc()
    for name in ("tcn", "calibrated_unicycle", "gru", "constant_velocity", "transformer"):
        del doc["models"][name]
    line = next(ln for ln in _render(doc).splitlines() if ln.startswith("Strongest baseline"))
    assert "`unicycle`" in line
    assert "paired difference -0.300 m [-0.350, -0.250], significantly better" in line


def test_overlapping_intervals_give_no_conclusion_and_no_intervals_say_not_computed():
    doc = make_doc(tcn_60=0.72)  # [0.67, 0.77] overlaps pincode's [0.65, 0.75]
    line = next(ln for ln in _render(doc).splitlines() if ln.startswith("Strongest baseline"))
    assert "`tcn`" in line and "overlap: no conclusion" in line and "significantly" not in line
    line = next(ln for ln in _render(make_doc(intervals=False)).splitlines() if ln.startswith("Strongest baseline"))
    assert "`tcn` (0.840 m)" in line and "interval not computed" in line


def test_doc_without_uncertainty_renders_without_intervals_and_says_so():
    md = _render(make_doc(intervals=False))
    for heading in TABLE_HEADINGS:
        assert heading in md
    assert "Intervals: not computed" in md
    assert "[" not in md.split("### Table I", 1)[1].split("Paper columns", 1)[0]  # no interval anywhere in Table I
    row = _row(md, "### Table I", "`tcn`")
    assert row[1:4] == ["0.220", "0.270", "0.840"]
    assert row[4] == "0.84x"  # the ratio of the point estimates, unmarked
    assert f" {MARK} |" not in md


def test_table2_switches_and_paper_figures():
    md = _render(make_doc())
    assert _header(md, "### Table II")[:4] == ["model", "goal controls", "physics losses", "unicycle prior"]
    no_physics = _row(md, "### Table II", "`pincode_no_physics`")
    assert no_physics[1:4] == ["yes", "no", "no"]
    assert no_physics[4:7] == ["0.210 [0.160, 0.260]", "0.300 [0.250, 0.350]", "0.930 [0.880, 0.980]"]
    assert no_physics[7] == "0.21 / 0.30 / 0.93"
    assert _row(md, "### Table II", "`node_no_controls`")[1:4] == ["no", "yes", "no"]
    assert _row(md, "### Table II", "`node_no_controls`")[7] == "0.55 / 1.22 / 7.29"
    assert (
        _row(md, "### Table II", "`pincode` (= `pincode_per_robot`), stage `curriculum_240`")[7] == "0.18 / 0.24 / 0.77"
    )
    assert "`pincode_no_prior`" in md.split("### Table II", 1)[1].split("### ", 1)[0]  # named as not evaluated


def test_curriculum_table_stages_ratios_and_paper():
    md = _render(make_doc())
    header = _header(md, "### Curriculum")
    assert header[1] == "60 s stage (`pincode_per_robot@cde_60`)"
    assert header[2] == "240 s stage (`pincode`)"  # the chosen model is the 240 s stage
    assert [_row(md, "### Curriculum", f"{h} s")[0] for h in (60, 120, 180, 240)] == ["60 s", "120 s", "180 s", "240 s"]
    r240 = _row(md, "### Curriculum", "240 s")
    assert r240[1] == "5.100 [5.050, 5.150]" and r240[4] == "7.500 [7.450, 7.550]"
    assert r240[-2] == f"0.33x [0.31, 0.35] {MARK}"
    assert r240[-1] == "0.37x (2.82 / 7.67 m)"
    r120 = _row(md, "### Curriculum", "120 s")
    assert r120[-2] == "0.48x" and r120[-1] == "-"  # no paired ratio in the JSON; no paper number at 120 s
    assert _row(md, "### Curriculum", "60 s")[-1] == "0.79x (0.77 / 0.98 m)"


def test_table3_only_with_fleet_and_with_paper_figures():
    md = _render(make_doc(fleet=True))
    assert "### Table III: from 10 to 100 robots" in md
    part = md.split("### Table III", 1)[1].split("\n### ", 1)[0]
    rows = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in part.splitlines() if ln.startswith("| `")]
    assert [r[:3] for r in rows] == [
        ["`pincode_per_robot`", "10", "as trained"],
        ["`pincode_per_robot`", "100", "zero-shot"],
        ["`pincode_per_robot_finetuned`", "100", "fine-tuned"],
        ["`unicycle`", "10", "-"],
        ["`unicycle`", "100", "-"],
    ]
    assert rows[1][3:6] == ["0.123", "0.160", "0.541"] and rows[1][-1] == "0.12 / 0.16 / 0.54"
    assert rows[2][5] == "0.462" and rows[2][-1] == "0.11 / 0.15 / 0.46"
    assert rows[0][5] == "0.700 [0.650, 0.750]" and rows[0][-1] == "0.18 / 0.24 / 0.77"
    assert "45 %" in part


def test_moving_table_counts():
    md = _render(make_doc())
    row = _row(md, "### Moving and standing robots at 60 s", "`unicycle`")
    assert row[1:] == ["1.000 [0.950, 1.050]", "1.500", "0.500", "40 / 120"]


def test_paper_figures_match_the_paper():
    assert PAPER.unicycle_ade_m == {60: 0.98, 240: 7.67} and PAPER.pincode_ade_m == {60: 0.77, 240: 2.82}
    assert PAPER.table1["tcn"].ade_60_m == 0.84 and PAPER.table1["transformer"].at(5) is None
    assert PAPER.table2[(True, False)].ade_60_m == 0.93 and PAPER.table3["finetuned"].ade_60_m == 0.46
    assert round(1 / PAPER.ratio_to_unicycle(2.82, 240), 1) == 2.7  # the paper's "2.7x"
    with pytest.raises(TypeError):
        PAPER.unicycle_ade_m[60] = 1.0  # frozen
    custom = PaperFigures(unicycle_ade_m={60: 1.0})
    md = render_results(make_doc(), profile="demo", command="c", machine="m", paper=custom)
    assert _row(md, "### Table I", "`gru`")[7] == "1.22x"


def test_write_results_replaces_only_its_own_section(tmp_path):
    path = tmp_path / "docs" / "results.md"
    demo1 = _render(make_doc(), "demo")
    bench = _render(make_doc(tcn_60=0.91), "bench")
    demo2 = _render(make_doc(tcn_60=0.95), "demo")
    assert write_results(path, "demo", demo1) == path
    write_results(path, "bench", bench)
    before = path.read_text()
    bench_block = before[before.index("<!-- results:bench begin -->") : before.index("<!-- results:bench end -->")]
    write_results(path, "demo", demo2)
    text = path.read_text()
    assert text.startswith("# Results\n")
    assert "regenerated by `pincode evaluate --tables" in text and "never edit it by hand" in text
    for marker in (
        "<!-- results:demo begin -->",
        "<!-- results:demo end -->",
        "<!-- results:bench begin -->",
        "<!-- results:bench end -->",
    ):
        assert text.count(marker) == 1, marker
    assert bench_block in text  # bench unchanged
    demo = text[text.index("<!-- results:demo begin -->") : text.index("<!-- results:demo end -->")]
    assert "`tcn` (0.950 [0.900, 1.000] m)" in demo and "0.840 [0.790, 0.890]" not in demo
    assert text.index("results:demo begin") < text.index("results:bench begin")  # kept in place
    assert text.count("# Results\n") == 1
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".tmp-")]


def test_a_deployable_section_goes_first_and_says_its_controls(tmp_path):
    path = tmp_path / "results.md"
    logged = make_doc()
    known = dict(make_doc(tcn_60=0.97), controls="known", plan_coverage=0.23)
    assert section_name("demo", logged) == "demo" and section_name("demo", known) == "demo-deployable"
    write_results(path, "demo", _render(logged, "demo"))
    write_results(path, "demo-deployable", _render(known, "demo"), before="demo")
    text = path.read_text()
    assert text.index("results:demo-deployable begin") < text.index("results:demo begin")
    deployable = text[text.index("results:demo-deployable begin") : text.index("results:demo-deployable end")]
    assert "## demo profile: deployable forecast (inputs known at the start)" in deployable
    assert "a known plan covers 23 % of the horizon" in deployable
    # regenerated, it stays where it is
    write_results(path, "demo-deployable", _render(known, "demo"), before="demo")
    assert path.read_text() == text


def test_write_results_refuses_bad_names_and_broken_markers(tmp_path):
    path = tmp_path / "results.md"
    with pytest.raises(ValueError, match="section name"):
        write_results(path, "my profile", "x")
    with pytest.raises(ValueError, match="marker"):
        write_results(path, "demo", "<!-- results:bench end -->")
    path.write_text("# Results\n\n<!-- results:demo begin -->\nold\n")
    with pytest.raises(DataError, match="1 begin and 0 end"):
        write_results(path, "demo", "new")
    assert path.read_text() == "# Results\n\n<!-- results:demo begin -->\nold\n"


def test_render_refuses_a_doc_that_is_not_an_evaluation_json():
    with pytest.raises(DataError, match="'models'"):
        render_results(
            {"dataset": "x", "split": "test", "windows": 1, "horizons_s": [5]}, profile="demo", command="c", machine="m"
        )


def test_renders_a_real_evaluation_json_with_intervals(tmp_path):
    """The JSON that `EvalResult.to_json` writes (alias, paired bootstrap on hour blocks) renders end to end."""
    import json

    import numpy as np
    from eval_fleet import Oracle, synthetic_batches

    from pincode.baselines.constant_velocity import ConstantVelocityForecaster
    from pincode.baselines.unicycle import UnicycleForecaster
    from pincode.eval.config import EvalConfig
    from pincode.eval.evaluate import evaluate_batches, with_intervals

    batches = synthetic_batches()
    models = {
        "pincode_per_robot": Oracle(batches),
        "unicycle": UnicycleForecaster(),
        "constant_velocity": ConstantVelocityForecaster(),
    }
    result = evaluate_batches(
        models, batches, (5, 10, 30), dataset_id="synthetic", split="test", aliases={"pincode": "pincode_per_robot"}
    )
    start_s = 19_700 * 86400 + 3600 * np.arange(result.windows) / 2  # two windows per hour block
    doc = json.loads(json.dumps(with_intervals(result, start_s, EvalConfig(interval_draws=200)).to_json()))
    md = _render(doc)
    for heading in ("### Table I", "### Table II", "### Curriculum", "### Moving and standing robots at 30 s"):
        assert heading in md
    assert "over 6 hour blocks (200 draws)" in md
    oracle = _row(md, "### Table I", "`pincode` (= `pincode_per_robot`)")
    assert oracle[1:4] == ["0.000 [0.000, 0.000]"] * 3  # the oracle is exact
    assert oracle[4] == f"0.00x [0.00, 0.00] {MARK}"
    line = next(ln for ln in md.splitlines() if ln.startswith("Strongest baseline at 30 s"))
    assert "`unicycle`" in line and "significantly better" in line
    assert "No curriculum horizon (60 to 240 s) was evaluated." in md  # 30 s windows
