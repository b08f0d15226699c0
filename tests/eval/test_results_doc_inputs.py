"""docs/results.md with the issue-28 rows: the ``*_full`` baselines in Table I (ordered, described,
rivals of PINCoDE) and the ablations of every input in Table II, with what each row reads."""

from __future__ import annotations

from tests.eval.test_results_doc import HORIZONS, _model, _render, _row, make_doc

FULL_INPUTS = {
    "controls": True,
    "physics": True,
    "prior": True,
    "history_s": 300,
    "calibration": True,
    "correction": True,
    "heading": True,
}


def _ade(*values):
    return dict(zip(HORIZONS, values))


def _doc(recorded: bool = True) -> dict:
    """make_doc's JSON plus the ``*_full`` baselines and the new ablations (``info.inputs`` when ``recorded``)."""
    doc = make_doc()
    models = doc["models"]

    def info(**switched):
        return {"inputs": {**FULL_INPUTS, **switched}} if recorded else {}

    for name in ("pincode", "pincode_per_robot"):
        models[name]["info"] = {**models[name]["info"], **info()}
    baseline = {k: v for k, v in FULL_INPUTS.items() if k not in ("physics", "prior")}
    models["gru_full"] = _model(_ade(0.25, 0.33, 0.95), params=1_100_000, info={"inputs": baseline} if recorded else {})
    models["tcn_full"] = _model(_ade(0.21, 0.26, 0.80), params=1_100_000, info={"inputs": baseline} if recorded else {})
    models["pincode_no_history"] = _model(
        _ade(0.21, 0.27, 0.76, 1.3), params=1_000_000, info=info(history_s=0, calibration=False, correction=False)
    )
    models["pincode_no_calibration"] = _model(_ade(0.2, 0.26, 0.74), params=1_100_000, info=info(calibration=False))
    models["pincode_no_heading"] = _model(_ade(0.2, 0.25, 0.72), params=1_100_000, info=info(heading=False))
    models["node_no_controls_no_physics"] = _model(
        _ade(0.6, 1.3, 7.4), params=1_100_000, info=info(controls=False, physics=False, prior=False, heading=False)
    )
    return doc


def test_table1_orders_and_describes_the_full_baselines_and_counts_them_as_rivals():
    md = _render(_doc())
    table1 = md.split("### Table I", 1)[1].split("\n### ", 1)[0]
    labels = [line.split("|")[1].strip() for line in table1.splitlines() if line.startswith("| `")]
    learned = [label for label in labels if label.strip("`") in ("gru", "tcn", "transformer", "gru_full", "tcn_full")]
    assert learned == ["`gru`", "`tcn`", "`transformer`", "`gru_full`", "`tcn_full`"]  # plain first, then _full
    joint = next(i for i, label in enumerate(labels) if label.startswith("`pincode_joint`"))
    assert labels.index("`tcn_full`") < joint  # among the baselines, before PINCoDE's other rows
    assert _row(md, "### Table I", "`gru_full`")[1:4] == [
        "0.250 [0.200, 0.300]",
        "0.330 [0.280, 0.380]",
        "0.950 [0.900, 1.000]",
    ]
    assert "`*_full` rows (`gru_full`, `tcn_full`)" in table1
    assert "last 300 s with the online odometry calibration and a learnt correction" in table1
    assert "its own history encoder included" in table1
    # tcn_full (0.80 m at 60 s) is now the strongest baseline: a rival of PINCoDE like the plain ones
    assert "Strongest baseline at 60 s: `tcn_full`" in table1


def test_table2_has_a_row_per_input_ablation_with_what_each_row_reads():
    md = _render(_doc())
    header = md.split("### Table II", 1)[1].split("\n", 3)[2]
    cells = [c.strip() for c in header.strip().strip("|").split("|")]
    assert cells[:4] == ["model", "goal controls", "physics losses", "unicycle prior"]
    assert cells[-4:] == ["history", "online calibration", "heading features", "reference reader"]
    chosen = _row(md, "### Table II", "`pincode` (= `pincode_per_robot`), stage `curriculum_240`")
    assert chosen[-4:-1] == ["300 s", "yes", "yes"]
    history = _row(md, "### Table II", "`pincode_no_history`")
    assert history[1:4] == ["yes", "yes", "yes"]  # the prior is the chosen model's
    assert history[-5:-1] == ["- (no such row)", "no", "no", "yes"]
    assert _row(md, "### Table II", "`pincode_no_calibration`")[-4:-1] == ["300 s", "no", "yes"]
    assert _row(md, "### Table II", "`pincode_no_heading`")[-4:-1] == ["300 s", "yes", "no"]
    both = _row(md, "### Table II", "`node_no_controls_no_physics`")
    assert both[1:4] == ["no", "no", "no"]
    assert both[7] == "0.59 / 1.28 / 7.31"  # the paper's row without goal controls and physics
    assert both[-4:-1] == ["300 s", "yes", "no"]
    table2 = md.split("### Table II", 1)[1].split("\n### ", 1)[0]
    assert "(not run here)" not in table2  # the paper's last row is run now
    assert "Not evaluated: `pincode_no_prior`" in table2


def test_table2_without_recorded_inputs_says_what_each_ablation_switches_off():
    md = _render(_doc(recorded=False))
    assert (
        _row(md, "### Table II", "`pincode` (= `pincode_per_robot`), stage `curriculum_240`")[-4:-1]
        == ["not recorded"] * 3
    )
    assert _row(md, "### Table II", "`pincode_no_history`")[-4:-1] == ["no", "no", "not recorded"]
    assert _row(md, "### Table II", "`pincode_no_heading`")[-4:-1] == ["not recorded", "not recorded", "no"]
    table1 = md.split("### Table I", 1)[1].split("\n### ", 1)[0]
    assert "its inputs were not recorded in this JSON" in table1


def test_a_doc_without_the_new_rows_names_them_as_not_evaluated():
    md = _render(make_doc())
    table2 = md.split("### Table II", 1)[1].split("\n### ", 1)[0]
    for name in ("pincode_no_history", "pincode_no_calibration", "pincode_no_heading", "node_no_controls_no_physics"):
        assert f"`{name}`" in table2.split("Not evaluated:", 1)[1], name
    assert "(not run here)" in table2
    assert "`*_full` rows" not in md


def test_a_model_that_reads_the_fit_as_context_only_says_so_in_table2_and_under_table1():
    """A known-input model keeps the online fit in its history context but does not apply it to the plans'
    references (``calibrates_controls`` false): its calibration cell says ``fit in context``, its ablation
    without calibration still ``no``, and the ``*_full`` note says the references go uncalibrated."""
    doc = _doc()
    for entry in doc["models"].values():
        inputs = entry.get("info", {}).get("inputs")
        if inputs and inputs.get("calibration"):
            inputs["calibrates_controls"] = False
    md = _render(doc)
    chosen = _row(md, "### Table II", "`pincode` (= `pincode_per_robot`), stage `curriculum_240`")
    assert chosen[-4:-1] == ["300 s", "fit in context", "yes"]
    assert _row(md, "### Table II", "`pincode_no_calibration`")[-4:-1] == ["300 s", "no", "yes"]
    table1 = md.split("### Table I", 1)[1].split("\n### ", 1)[0]
    assert "not applied to the plans' references" in table1


def test_a_model_with_a_reference_reader_and_its_ablation_say_so_in_table2():
    """The chosen model records its reader's width (``info.inputs.reader``); ``pincode_no_reader`` has none; a
    row whose JSON predates the reader (no ``reader`` key) reads ``no``."""
    doc = _doc()
    models = doc["models"]
    for name in ("pincode", "pincode_per_robot"):
        models[name]["info"]["inputs"] = {**models[name]["info"]["inputs"], "reader": 8}
    models["pincode_no_reader"] = _model(
        _ade(0.2, 0.25, 0.73), params=1_000_000, info={"inputs": {**FULL_INPUTS, "reader": 0}}
    )
    md = _render(doc)
    assert _row(md, "### Table II", "`pincode` (= `pincode_per_robot`), stage `curriculum_240`")[-1] == "yes"
    assert _row(md, "### Table II", "`pincode_no_reader`")[-4:] == ["300 s", "yes", "yes", "no"]
    assert _row(md, "### Table II", "`pincode_no_heading`")[-1] == "no"  # recorded before the reader
    not_evaluated = md.split("### Table II", 1)[1].split("Not evaluated:", 1)[1].split(" (`pincode evaluate", 1)[0]
    assert "`pincode_no_prior`" in not_evaluated and "`pincode_no_reader`" not in not_evaluated


def test_the_full_baselines_note_names_the_idle_flag_when_they_read_it():
    doc = _doc()
    for name in ("gru_full", "tcn_full"):
        doc["models"][name]["info"]["inputs"]["idle"] = True
    table1 = _render(doc).split("### Table I", 1)[1].split("\n### ", 1)[0]
    assert "and at every step whether the controls move again later (PINCoDE's idle channel)" in table1
    assert "whether the controls move again" not in _render(_doc()).split("### Table I", 1)[1].split("\n### ", 1)[0]
