"""``docs/results.md``: the paper's tables regenerated from the evaluation JSON, one section per profile.

:func:`render_results` turns one evaluation JSON (:meth:`pincode.eval.evaluate.EvalResult.to_json`,
DESIGN §6, with an optional ``"fleet"`` key from :meth:`pincode.forecast.fleet.FleetResult.to_json`)
into one Markdown section: how it was made (command, machine, dataset, split days, windows,
intervals), then

- Table I: every model's ADE at 5, 10 and 60 s with its interval, its ratio to the unicycle at
  60 s (paired interval, `` *`` where the paired difference excludes 0), its parameters, and the
  paper's figures beside; a line naming the strongest baseline and whether PINCoDE beats it;
- Table II: the ablations (what each switches off: goal controls, physics, prior, and PINCoDE's inputs,
  history, online calibration and heading features) beside the paper's Table II;
- the curriculum table: the 60 s stage, the 240 s stage, the chosen model, the unicycle and the
  calibrated unicycle at 60 to 240 s, and chosen / unicycle beside the paper's ratio;
- Table III (with ``"fleet"``): 10 robots, zero-shot and fine-tuned on the fleet's windows, unicycle;
- the moving / standing split at 60 s.

:func:`write_results` keeps one such section per profile between
``<!-- results:<profile> begin -->`` and ``<!-- results:<profile> end -->`` and replaces only the
section it is given. :data:`PAPER` holds the paper's numbers (:class:`PaperFigures`).

Metres are printed with 3 decimals, ratios with 2 and an ``x``; ``-`` where a model was not scored
at a horizon (learned baselines stop at the horizon they were trained for). The paper's own figures
are printed as published (2 decimals).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from pincode.core.atomic import write_text_atomic
from pincode.core.errors import DataError
from pincode.eval.model_inputs import (
    ABLATION_ROWS,
    INPUT_COLUMNS,
    full_baselines_note,
    input_cells,
    recorded_inputs,
)
from pincode.eval.plan_situation import STANDING_BELOW_MPS
from pincode.model.config import ABLATIONS
from pincode.report.evaluation_report import markdown_table, params_label

TABLE_HORIZONS = (5, 10, 60)
"""Horizons [s] of Tables I-III."""
CURRICULUM_HORIZONS = (60, 120, 180, 240)
"""Horizons [s] of the curriculum table."""
HEADLINE_S = 60
"""The horizon [s] of the ratio column, the strongest-baseline line and the moving / standing table."""
REFERENCE = "unicycle"
CALIBRATED = ("calibrated_unicycle", "calibrated_unicycle_per_robot")
LEARNED = ("gru", "lstm", "tcn", "transformer", "gru_full", "lstm_full", "tcn_full", "transformer_full")
DIAGNOSTICS = ("unicycle_true_controls",)
"""Models that are not forecasters in the paper's sense (they read what a forecaster may not)."""
SWITCHES = {  # evaluation name -> (goal controls, physics losses, unicycle prior; None: the chosen model's)
    name: (row.controls, row.physics, row.prior) for name, row in ABLATION_ROWS.items()
}
"""The ablations (pincode.model.ablations; their inputs' switches in pincode.eval.model_inputs.ABLATION_ROWS)."""
FINETUNED = "_finetuned"  # pincode.forecast.fleet.FINETUNED (not imported: fleet pulls in pandas and torch)
MARK = "*"
"""Appended (after a space) to a ratio whose paired difference to the unicycle excludes 0."""


# ---- the paper's figures ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class PaperRow:
    """One row of a paper table: ADE [m] at 5, 10 and 60 s (None where the paper prints ``-``)."""

    ade_5_m: float | None
    """ADE at 5 s [m]."""
    ade_10_m: float | None
    """ADE at 10 s [m]."""
    ade_60_m: float | None
    """ADE at 60 s [m]."""
    params: str = ""
    """The paper's parameter count as printed (Table I only)."""

    def at(self, horizon_s: int) -> float | None:
        """The ADE at ``horizon_s`` (5, 10 or 60), None for any other horizon."""
        return {5: self.ade_5_m, 10: self.ade_10_m, 60: self.ade_60_m}.get(int(horizon_s))

    def text(self) -> str:
        """``"0.18 / 0.24 / 0.77"`` (5 / 10 / 60 s, metres, as published)."""
        return " / ".join(_paper_m(v) for v in (self.ade_5_m, self.ade_10_m, self.ade_60_m))


def _frozen(d: dict) -> Mapping:
    return MappingProxyType(dict(d))


@dataclass(frozen=True)
class PaperFigures:
    """The numbers of the PINCoDE paper (``shared/paper/pincode_paper.tex``) that the tables sit beside."""

    table1: Mapping[str, PaperRow] = field(
        default_factory=lambda: _frozen(
            {
                "gru": PaperRow(0.29, 0.39, 1.22, "1.2M"),
                "lstm": PaperRow(0.25, 0.30, 0.88, "1.5M"),
                "tcn": PaperRow(0.22, 0.27, 0.84, "1.5M"),
                "transformer": PaperRow(None, None, 1.33, "1.4M"),  # fixed sequence length: not run at 5 / 10 s
                "pincode": PaperRow(0.18, 0.24, 0.77, "1.1M (+2.1M frozen AE)"),
            }
        )
    )
    """Table I (``tab:baseline_comparison``), 10 robots, by evaluation name. PINCoDE's 1.1M are the
    active (vector field) parameters; the frozen autoencoder adds 2.1M."""
    table2: Mapping[tuple[bool, bool], PaperRow] = field(
        default_factory=lambda: _frozen(
            {
                (False, False): PaperRow(0.59, 1.28, 7.31),
                (False, True): PaperRow(0.55, 1.22, 7.29),
                (True, False): PaperRow(0.21, 0.30, 0.93),
                (True, True): PaperRow(0.18, 0.24, 0.77),
            }
        )
    )
    """Table II (``tab:ablation``), by (goal controls, physics). The paper has no unicycle-prior switch."""
    table3: Mapping[str, PaperRow] = field(
        default_factory=lambda: _frozen(
            {
                "zero_shot": PaperRow(0.12, 0.16, 0.54),
                "finetuned": PaperRow(0.11, 0.15, 0.46),
            }
        )
    )
    """Table III (``tab:scalability``), 100 robots, the 10-robot model zero-shot and fine-tuned."""
    pincode_ade_m: Mapping[int, float] = field(default_factory=lambda: _frozen({60: 0.77, 240: 2.82}))
    """Section "Curriculum Learning" (text on Fig. ``fig:curriculum_learning``): PINCoDE's ADE [m] by
    horizon [s]; 240 s is the curriculum model. The figure's 120 / 180 s values are not in the text."""
    unicycle_ade_m: Mapping[int, float] = field(default_factory=lambda: _frozen({60: 0.98, 240: 7.67}))
    """Same section: the unicycle's ADE [m] by horizon [s] (the paper's Table I has no unicycle row)."""
    fleet_moving_share_max: float = 0.5
    """Section "Scalability": "no more than 50 % of the robots are mobile within each one minute window"."""

    def ratio_to_unicycle(self, ade_m: float | None, horizon_s: int) -> float | None:
        """``ade_m`` over the paper's unicycle at ``horizon_s``; None where either is missing."""
        ref = self.unicycle_ade_m.get(int(horizon_s))
        return None if ade_m is None or not ref else ade_m / ref


PAPER = PaperFigures()
"""The paper's figures (see :class:`PaperFigures` for the table or section of each)."""


# ---- reading the evaluation JSON --------------------------------------------------------------------------
def _check_doc(doc: Any) -> None:
    if not isinstance(doc, Mapping):
        raise DataError(f"evaluation JSON: expected an object, got {type(doc).__name__}")
    missing = [k for k in ("dataset", "split", "windows", "horizons_s", "models") if k not in doc]
    if missing:
        raise DataError(
            f"evaluation JSON lacks {', '.join(repr(k) for k in missing)} "
            "(expected the output of `pincode evaluate --json`, DESIGN §6)"
        )
    if not isinstance(doc["models"], Mapping) or not doc["models"]:
        raise DataError("evaluation JSON: 'models' must be a non-empty object of model name -> metrics")


def _get(entry: Mapping, key: str, horizon_s: int) -> Any:
    """``entry[key][str(horizon_s)]`` or None."""
    value = entry.get(key)
    return value.get(str(int(horizon_s))) if isinstance(value, Mapping) else None


def _reference(doc: Mapping) -> str | None:
    """The model the JSON's paired ratios are taken against (None without intervals)."""
    unc = doc.get("uncertainty")
    return unc.get("reference") if isinstance(unc, Mapping) else None


def chosen_model(doc: Mapping) -> str | None:
    """The row called PINCoDE: ``pincode`` (the profile's alias), else the first plain PINCoDE model."""
    models = doc["models"]
    if "pincode" in models:
        return "pincode"
    for name in models:
        if name.startswith("pincode_") and "@" not in name and name not in SWITCHES:
            return name
    return None


def _target(doc: Mapping, name: str | None) -> str | None:
    """The model an alias stands for (``name`` itself when it is none)."""
    if name is None:
        return None
    return doc["models"][name].get("alias_of") or name


def _is_diagnostic(name: str) -> bool:
    return name in DIAGNOSTICS or "true_controls" in name


def _is_pincode(name: str) -> bool:
    return name.startswith("pincode") or name in SWITCHES


def is_baseline(name: str, entry: Mapping) -> bool:
    """A rival of PINCoDE: not a PINCoDE model, stage or ablation, not an alias, not a diagnostic."""
    return not (_is_pincode(name) or _is_diagnostic(name) or entry.get("alias_of"))


def model_order(doc: Mapping) -> list[str]:
    """Rows of Table I: PINCoDE, the calibrated unicycles, unicycle, constant velocity, learned baselines,
    other baselines, other PINCoDE layouts and stages, ablations, diagnostics (the alias's target is
    left out: it is the ``pincode`` row)."""
    models = doc["models"]
    chosen = chosen_model(doc)
    target = _target(doc, chosen)

    def rank(item: tuple[int, str]) -> tuple[int, int, int]:
        i, name = item
        if name == chosen:
            return (0, 0, i)
        if name in CALIBRATED:
            return (1, CALIBRATED.index(name), i)
        if name == REFERENCE:
            return (2, 0, i)
        if name == "constant_velocity":
            return (3, 0, i)
        if name in LEARNED:
            return (4, LEARNED.index(name), i)
        if _is_diagnostic(name):
            return (8, 0, i)
        if name in SWITCHES:
            return (7, list(SWITCHES).index(name), i)
        if _is_pincode(name):
            return (6, 0, i)
        return (5, 0, i)

    names = [n for n in models if not (n == target and n != chosen)]
    return [n for _, n in sorted(enumerate(names), key=rank)]


def _stage(entry: Mapping) -> str:
    info = entry.get("info")
    return str(info.get("stage", "")) if isinstance(info, Mapping) else ""


def _layout(entry: Mapping) -> str:
    info = entry.get("info")
    return str(info.get("layout", "")) if isinstance(info, Mapping) else ""


def stage_model(doc: Mapping, stage: str) -> str | None:
    """The evaluated model of training ``stage`` (``cde_60``, ``curriculum_240``) of the chosen layout.

    The chosen model itself when its ``info.stage`` is ``stage``; else ``<chosen>@<stage>``; else a
    model of the chosen layout whose ``info.stage`` is ``stage``; else any model named ``*@<stage>``.
    """
    models = doc["models"]
    target = _target(doc, chosen_model(doc))
    if target is None:
        return None
    if _stage(models[target]) == stage:
        return chosen_model(doc)
    if f"{target}@{stage}" in models:
        return f"{target}@{stage}"
    layout = _layout(models[target])
    for name, entry in models.items():
        if name not in SWITCHES and _stage(entry) == stage and _layout(entry) == layout and not entry.get("alias_of"):
            return name
    return next((n for n in models if n.endswith("@" + stage)), None)


# ---- formatting --------------------------------------------------------------------------------------------
def _paper_m(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def fmt_m(value: float | None, interval: Any = None) -> str:
    """``"0.879 [0.851, 0.905]"`` (metres, 3 decimals), ``"0.879"`` without an interval, ``"-"`` for None."""
    if value is None:
        return "-"
    if interval is None:
        return f"{value:.3f}"
    lo, hi = interval
    return f"{value:.3f} [{lo:.3f}, {hi:.3f}]"


def fmt_ratio(value: float | None, interval: Any = None, significant: bool = False) -> str:
    """``"0.79x [0.75, 0.83] *"``: 2 decimals, the interval when given, :data:`MARK` when significant."""
    if value is None:
        return "-"
    text = f"{value:.2f}x"
    if interval is not None:
        lo, hi = interval
        text += f" [{lo:.2f}, {hi:.2f}]"
    return text + (f" {MARK}" if significant else "")


def _cell(doc: Mapping, name: str, horizon_s: int, models: Mapping | None = None) -> str:
    entry = (models or doc["models"])[name]
    return fmt_m(_get(entry, "ade_m", horizon_s), _get(entry, "ade_ci_m", horizon_s))


def _label(doc: Mapping, name: str) -> str:
    entry = doc["models"][name]
    label = f"`{name}`"
    if entry.get("alias_of"):
        label += f" (= `{entry['alias_of']}`)"
    stage = _stage(entry)
    if stage and "@" not in name:
        label += f", stage `{stage}`"
    if _is_diagnostic(name):
        label += " (diagnostic)"
    return label


def ratio_cell(doc: Mapping, name: str, horizon_s: int) -> str:
    """``name``'s ADE over the unicycle's at ``horizon_s``: the JSON's paired ratio and interval when its
    reference is the unicycle (with :data:`MARK` where the paired difference excludes 0), else the ratio
    of the point estimates."""
    models = doc["models"]
    if REFERENCE not in models:
        return "-"
    if _target(doc, name) == REFERENCE:
        return "1.00x (reference)"
    entry = models[name]
    if _reference(doc) == REFERENCE and _get(entry, "ratio_to_reference", horizon_s) is not None:
        return fmt_ratio(
            _get(entry, "ratio_to_reference", horizon_s),
            _get(entry, "ratio_to_reference_ci", horizon_s),
            _get(entry, "significant_vs_reference", horizon_s) is True,
        )
    a, u = _get(entry, "ade_m", horizon_s), _get(models[REFERENCE], "ade_m", horizon_s)
    return fmt_ratio(a / u) if a is not None and u else "-"


def _horizons(doc: Mapping, wanted: tuple[int, ...]) -> list[int]:
    """The ``wanted`` horizons evaluated; when the last of them is missing (windows shorter than 60 s),
    the longest evaluated horizon below it is added in its place."""
    have = sorted(int(h) for h in doc["horizons_s"])
    shown = [h for h in wanted if h in have]
    if wanted[-1] not in have:
        below = [h for h in have if h < wanted[-1] and h not in shown]
        if below:
            shown.append(below[-1])
    return sorted(shown) or have[: min(3, len(have))]


def _headline(hs: list[int]) -> int:
    return HEADLINE_S if HEADLINE_S in hs else hs[-1]


# ---- the sections ------------------------------------------------------------------------------------------
def intervals_note(doc: Mapping) -> str:
    """One sentence: how the intervals were made, or that there are none."""
    unc = doc.get("uncertainty")
    if not isinstance(unc, Mapping):
        return (
            "Intervals: not computed (the evaluation JSON has no `uncertainty`: intervals were off, "
            "`[evaluate] interval_draws = 0`, or the windows form a single block); every number is a "
            "point estimate and no ratio is marked significant."
        )
    level = float(unc.get("level", 0.95))
    text = (
        f"Intervals: {level:.0%} {unc.get('method', 'bootstrap')} over {unc.get('n_blocks', '?')} "
        f"{unc.get('blocks', '?')} blocks ({unc.get('draws', '?')} draws), the same draws for every model"
    )
    ref = unc.get("reference")
    if ref:
        text += (
            f"; ratios and differences are paired against `{ref}`, and `{MARK}` marks a ratio whose "
            "paired difference interval excludes 0"
        )
    return text + "."


def _intro(doc: Mapping, profile: str, command: str, machine: str) -> str:
    days = list(doc.get("split_days") or [])
    trajectories = doc.get("trajectories", doc["windows"] * doc.get("robots", 0))
    chosen = chosen_model(doc)
    known = doc.get("controls") == "known"
    title = (
        "deployable forecast (inputs known at the start)" if known else "the paper's protocol (logged future odometry)"
    )
    if known:
        coverage = doc.get("plan_coverage")
        controls = (
            "known at each window's start: the causal start and history (records at or before the start), "
            "the newest record's odometry and the references of the plans issued by then"
            + (
                f" (a known plan covers {100 * coverage:.0f} % of the horizon on average)"
                if coverage is not None
                else ""
            )
            + "; every model, baselines included, reads the same"
        )
    else:
        controls = (
            "logged: the spline start and the logged future odometry over the horizon, known only in hindsight "
            "(the paper's protocol; no live forecast has them)"
        )
    lines = [
        f"## {profile} profile: {title}",
        "",
        "Command:",
        "",
        "```sh",
        command.strip(),
        "```",
        "",
        f"- Machine: {machine}",
        f"- Dataset: `{doc['dataset']}`, split `{doc['split']}` (days: {', '.join(days) if days else 'not recorded'})",
        f"- Windows: {doc['windows']} x {doc.get('robots', '?')} robots ({trajectories} trajectories); "
        f"horizons {', '.join(str(h) for h in doc['horizons_s'])} s; ADE in metres",
        f"- Controls: {controls}",
        f"- {intervals_note(doc)}",
    ]
    if chosen is not None:
        entry = doc["models"][chosen]
        what = f"`{entry['alias_of']}`" if entry.get("alias_of") else f"`{chosen}`"
        stage = _stage(doc["models"][_target(doc, chosen)])
        lines.append(f"- PINCoDE (`{chosen}`) is {what}" + (f", training stage `{stage}`" if stage else ""))
    return "\n".join(lines) + "\n"


def baselines_section(doc: Mapping, paper: PaperFigures = PAPER) -> str:
    """Table I with the paper's figures and the strongest-baseline line."""
    hs = _horizons(doc, TABLE_HORIZONS)
    head = _headline(hs)
    chosen = chosen_model(doc)
    header = (
        ["model"]
        + [f"ADE {h} s" for h in hs]
        + [f"ADE {head} s / unicycle", "#params", "paper ADE 60 s", "paper / paper unicycle @60 s", "paper #params"]
    )
    rows = []
    for name in model_order(doc):
        entry = doc["models"][name]
        key = "pincode" if name == chosen else name
        prow = paper.table1.get(key)
        if prow is not None:
            p60, pparams = _paper_m(prow.ade_60_m), prow.params
            pratio = fmt_ratio(paper.ratio_to_unicycle(prow.ade_60_m, 60))
        elif name == REFERENCE and 60 in paper.unicycle_ade_m:
            p60, pratio, pparams = _paper_m(paper.unicycle_ade_m[60]) + " (text)", "1.00x", "-"
        else:
            p60, pratio, pparams = "-", "-", "-"
        rows.append(
            [_label(doc, name)]
            + [_cell(doc, name, h) for h in hs]
            + [ratio_cell(doc, name, head), params_label(entry.get("params")), p60, pratio, pparams]
        )
    text = "### Table I: PINCoDE against the baselines\n\n" + markdown_table(header, rows)
    text += (
        "\nPaper columns: the paper's Table I (10 robots), its PINCoDE (the joint layout) beside the chosen "
        "row. The paper's Table I has no unicycle row: its unicycle at 60 s, "
        f'{_paper_m(paper.unicycle_ade_m.get(60))} m, is from its Curriculum Learning text (marked "text"), '
        "and the paper's ratios divide by it.\n"
    )
    text += full_baselines_note(doc["models"])
    return text + "\n" + strongest_baseline_line(doc, head) + "\n"


def strongest_baseline(doc: Mapping, horizon_s: int) -> str | None:
    """The baseline (see :func:`is_baseline`) with the lowest ADE at ``horizon_s``, None if none was scored."""
    scored = [
        (float(_get(e, "ade_m", horizon_s)), n)
        for n, e in doc["models"].items()
        if is_baseline(n, e) and _get(e, "ade_m", horizon_s) is not None
    ]
    return min(scored)[1] if scored else None


def strongest_baseline_line(doc: Mapping, horizon_s: int) -> str:
    """Which baseline is strongest at ``horizon_s`` and whether PINCoDE beats it significantly.

    With the JSON's paired difference (the strongest baseline is the intervals' reference) that decides;
    otherwise the two ADE intervals give a conservative answer (disjoint: significant; overlapping:
    no conclusion, the paired interval was not computed); without intervals: "interval not computed".
    """
    best = strongest_baseline(doc, horizon_s)
    if best is None:
        return f"Strongest baseline at {horizon_s} s: none evaluated."
    models = doc["models"]
    b = models[best]
    text = f"Strongest baseline at {horizon_s} s: `{best}` ({_cell(doc, best, horizon_s)} m)."
    chosen = chosen_model(doc)
    a_ade = None if chosen is None else _get(models[chosen], "ade_m", horizon_s)
    if chosen is None or a_ade is None:
        return text + " No PINCoDE model was scored at this horizon."
    a = models[chosen]
    b_ade = float(_get(b, "ade_m", horizon_s))
    verb = "beats" if a_ade < b_ade else "does not beat"
    text += f" `{chosen}` ({_cell(doc, chosen, horizon_s)} m) {verb} it"
    diff = _get(a, "diff_to_reference_ci_m", horizon_s) if _reference(doc) == best else None
    if diff is None:  # the chosen model's paired comparison against every model (EvalResult intervals)
        diff = _get((a.get("paired") or {}).get(best) or {}, "diff_ci_m", horizon_s)
    if diff is not None:
        lo, hi = diff
        d = a_ade - b_ade
        if hi < 0:
            verdict = "significantly better"
        elif lo > 0:
            verdict = "significantly worse"
        else:
            verdict = "not significantly different (the interval contains 0)"
        return text + f": paired difference {d:+.3f} m [{lo:+.3f}, {hi:+.3f}], {verdict}."
    a_ci, b_ci = _get(a, "ade_ci_m", horizon_s), _get(b, "ade_ci_m", horizon_s)
    if a_ci is None or b_ci is None:
        return text + "; significance: interval not computed."
    if a_ci[1] < b_ci[0] or a_ci[0] > b_ci[1]:
        better = "better" if a_ci[1] < b_ci[0] else "worse"
        verdict = f"but the two ADE intervals do not overlap: significantly {better} (conservative)"
    else:
        verdict = "and the two ADE intervals overlap: no conclusion"
    return text + f"; the paired interval against `{best}` was not computed, {verdict}."


def _prior_of_chosen(doc: Mapping, name: str) -> str:
    info = doc["models"][_target(doc, name)].get("info") or {}
    for key in ("unicycle_prior", "prior"):
        if isinstance(info.get(key), bool):
            return "yes" if info[key] else "no"
    recorded = recorded_inputs(doc["models"][_target(doc, name)])
    if recorded is not None and isinstance(recorded.get("prior"), bool):
        return "yes" if recorded["prior"] else "no"
    # pincode_no_prior only exists for a model with a prior (pincode.model.ablations.applicable_ablations)
    return "yes" if ABLATIONS["no_prior"] in doc["models"] else "not recorded"


def ablation_section(doc: Mapping, paper: PaperFigures = PAPER) -> str:
    """Table II: the chosen model and its ablations, what each switches off, the paper's Table II beside,
    then PINCoDE's inputs each row sees (:mod:`pincode.eval.model_inputs`)."""
    hs = _horizons(doc, TABLE_HORIZONS)
    chosen = chosen_model(doc)
    models = doc["models"]
    chosen_entry = models[_target(doc, chosen)] if chosen is not None else None
    yn = {True: "yes", False: "no"}
    header = (
        ["model", "goal controls", "physics losses", "unicycle prior"]
        + [f"ADE {h} s" for h in hs]
        + ["paper ADE 5 / 10 / 60 s", *INPUT_COLUMNS]
    )
    rows = []
    if chosen is not None:
        assert chosen_entry is not None
        rows.append(
            [_label(doc, chosen), "yes", "yes", _prior_of_chosen(doc, chosen)]
            + [_cell(doc, chosen, h) for h in hs]
            + [paper.table2[(True, True)].text(), *input_cells(chosen_entry, None, None)]
        )
    for name, row in ABLATION_ROWS.items():
        if name in models:
            prow = paper.table2.get(row.paper) if row.paper is not None else None
            own = recorded_inputs(models[name])
            if row.prior is not None:
                prior = yn[row.prior]
            elif own is not None and isinstance(own.get("prior"), bool):
                prior = yn[own["prior"]]
            else:
                prior = _prior_of_chosen(doc, chosen) if chosen is not None else "-"
            rows.append(
                [_label(doc, name), yn[row.controls], yn[row.physics], prior]
                + [_cell(doc, name, h) for h in hs]
                + [prow.text() if prow else "- (no such row)", *input_cells(models[name], row, chosen_entry)]
            )
    if (False, False) in paper.table2 and ABLATIONS["no_controls_no_physics"] not in models:
        rows.append(
            ["(not run here)", "no", "no", "no"]
            + ["-" for _ in hs]
            + [paper.table2[(False, False)].text()]
            + ["-" for _ in INPUT_COLUMNS]
        )
    text = "### Table II: ablations\n\n" + markdown_table(header, rows)
    missing = [n for n in SWITCHES if n not in models]
    if missing:
        text += (
            f"\nNot evaluated: {', '.join(f'`{n}`' for n in missing)} (`pincode evaluate --train-ablations` "
            f"trains those that apply; `{ABLATIONS['no_prior']}` only exists for a model with a unicycle "
            f"prior, `{ABLATIONS['no_history']}` for one with a history encoder, `{ABLATIONS['no_calibration']}` "
            f"for one that also calibrates online, `{ABLATIONS['no_heading']}` for one whose field reads the "
            f"site heading, `{ABLATIONS['no_reader']}` for one with a reference reader).\n"
        )
    text += (
        '\nThe paper\'s Table II switches goal controls and physics (its "without physics" is '
        f"`{ABLATIONS['no_physics']}`: no physics losses and no prior); it has no unicycle-prior switch, so "
        f"`{ABLATIONS['no_prior']}` has no paper row, and no history, heading inputs or reference reader, so "
        f"neither have `{ABLATIONS['no_history']}`, `{ABLATIONS['no_calibration']}`, `{ABLATIONS['no_heading']}` "
        f"and `{ABLATIONS['no_reader']}`. The last four columns say what each row reads of PINCoDE's inputs "
        "(from its artifact's config; an ablation switches off only what its name says).\n"
    )
    return text


def curriculum_section(doc: Mapping, paper: PaperFigures = PAPER) -> str:
    """The 60 s and 240 s stages, the chosen model and the unicycles at 60 to 240 s; chosen / unicycle beside
    the paper's ratio."""
    have = [int(h) for h in doc["horizons_s"]]
    hs = [h for h in CURRICULUM_HORIZONS if h in have]
    title = "### Curriculum: PINCoDE against the unicycle over the horizon\n\n"
    if not hs:
        return title + "No curriculum horizon (60 to 240 s) was evaluated.\n"
    models = doc["models"]
    chosen = chosen_model(doc)
    columns = [
        ("60 s stage", stage_model(doc, "cde_60")),
        ("240 s stage", stage_model(doc, "curriculum_240")),
        ("chosen", chosen),
        ("unicycle", REFERENCE if REFERENCE in models else None),
    ]
    columns += [(n.replace("_", " "), n) for n in CALIBRATED if n in models]
    header = ["horizon"] + [f"{label} (`{name}`)" if name else label for label, name in columns]
    header += ["chosen / unicycle", "paper PINCoDE / unicycle"]
    rows = []
    for h in hs:
        row = [f"{h} s"] + [_cell(doc, name, h) if name else "-" for _, name in columns]
        row.append(ratio_cell(doc, chosen, h) if chosen and _get(models[chosen], "ade_m", h) is not None else "-")
        p, u = paper.pincode_ade_m.get(h), paper.unicycle_ade_m.get(h)
        row.append(f"{fmt_ratio(p / u)} ({_paper_m(p)} / {_paper_m(u)} m)" if p is not None and u else "-")
        rows.append(row)
    text = title + markdown_table(header, rows)
    missing = [label for label, name in columns[:2] if name is None]
    if missing:
        text += f"\nNot evaluated: the {' and the '.join(missing)} (no model with that `info.stage`).\n"
    text += (
        "\nPaper: its Curriculum Learning section (0.77 vs 0.98 m at 60 s; 2.82 vs 7.67 m at 240 s, the "
        '"2.7x" improvement); its 120 and 180 s values are only in a figure.\n'
    )
    return text


def fleet_section(doc: Mapping, paper: PaperFigures = PAPER) -> str:
    """Table III from ``doc["fleet"]``: each PINCoDE layout on 10 robots, zero-shot and fine-tuned on the
    fleet's windows, and the unicycle on both; the paper's Table III (and Table I for 10 robots) beside."""
    fleet = doc["fleet"]
    fmodels = fleet["models"]
    hs = _horizons(fleet, TABLE_HORIZONS)
    head = _headline(hs)
    robots = fleet.get("robots", "?")
    ten = doc.get("robots", 10)
    chosen_target = _target(doc, chosen_model(doc))
    bases = [n for n in fmodels if not n.endswith(FINETUNED) and n != REFERENCE]
    bases.sort(key=lambda n: n != chosen_target)
    header = (
        ["model", "robots", "training"]
        + [f"ADE {h} s" for h in hs]
        + [f"moving only {head} s", "paper ADE 5 / 10 / 60 s"]
    )
    rows = []

    def row(name: str, models: Mapping, n: Any, how: str, prow: PaperRow | None, shown: str | None = None) -> None:
        if name not in models:
            rows.append([f"`{shown or name}`", str(n), how] + ["-" for _ in hs] + ["-", prow.text() if prow else "-"])
            return
        rows.append(
            [f"`{shown or name}`", str(n), how]
            + [_cell(doc, name, h, models) for h in hs]
            + [fmt_m(_get(models[name], "ade_moving_m", head)), prow.text() if prow else "-"]
        )

    for name in bases:
        own = name == chosen_target
        row(name, doc["models"], ten, "as trained", paper.table1.get("pincode") if own else None)
        row(name, fmodels, robots, "zero-shot", paper.table3.get("zero_shot") if own else None)
        row(name + FINETUNED, fmodels, robots, "fine-tuned", paper.table3.get("finetuned") if own else None)
    row(REFERENCE, doc["models"], ten, "-", None)
    row(REFERENCE, fmodels, robots, "-", None)
    text = f"### Table III: from 10 to {robots} robots\n\n" + markdown_table(header, rows)
    share = _get(fleet, "moving_fraction", head) if isinstance(fleet.get("moving_fraction"), Mapping) else None
    text += (
        f"\nFleet windows: {fleet.get('windows', '?')} x {robots} robots (dataset `{fleet.get('dataset', '?')}`, "
        f"split `{fleet.get('split', '?')}`)"
    )
    if share is not None:
        text += (
            f"; moving at {head} s: {100 * share:.0f} % of the trajectories (paper: no more than "
            f"{100 * paper.fleet_moving_share_max:.0f} % within a minute)"
        )
    if fleet.get("group_size"):
        text += (
            f"; the joint layout runs each window in {fleet.get('groups_per_window')} spatial groups of "
            f"{fleet['group_size']} robots"
        )
    text += (
        ". Paper: its Table III for the fleet rows, its Table I for 10 robots, beside the chosen layout "
        "only (the paper has one PINCoDE). Fleet ADEs have no intervals unless the fleet JSON carries them.\n"
    )
    return text


def moving_section(doc: Mapping) -> str:
    """ADE over moving and over standing robots at 60 s (else the longest table horizon), with counts."""
    head = _headline(_horizons(doc, TABLE_HORIZONS))
    total = doc.get("trajectories", doc["windows"] * doc.get("robots", 0))
    header = ["model", f"ADE {head} s", "moving", "standing", "moving / all trajectories"]
    rows = []
    for name in model_order(doc):
        e = doc["models"][name]
        if _get(e, "ade_m", head) is None:
            rows.append([_label(doc, name), "-", "-", "-", "-"])
            continue
        moving = _get(e, "moving_trajectories", head)
        count = "-" if moving is None else f"{moving} / {total}"
        rows.append(
            [
                _label(doc, name),
                _cell(doc, name, head),
                fmt_m(_get(e, "ade_moving_m", head)),
                fmt_m(_get(e, "ade_standing_m", head)),
                count,
            ]
        )
    threshold = doc.get("moving_threshold_m", 0.5)
    return (
        f"### Moving and standing robots at {head} s\n\n"
        + markdown_table(header, rows)
        + f"\nA robot is moving when its true position gets farther than {threshold} m from its start within "
        "the horizon; the moving and standing ADEs are point estimates (no intervals).\n"
        + history_section(doc, head)
        + plan_section(doc, head)
    )


def history_section(doc: Mapping, head: int) -> str:
    """ADE at ``head`` s over the robots with a partial history (a gap in what the history encoder reads)
    and over those with a full one; empty when the evaluation read no history."""
    partial = doc.get("partial_history_trajectories")
    if partial is None:
        return ""
    total = doc.get("trajectories", doc["windows"] * doc.get("robots", 0))
    rows = []
    for name in model_order(doc):
        e = doc["models"][name]
        if _get(e, "ade_m", head) is None:
            continue
        rows.append(
            [
                _label(doc, name),
                _cell(doc, name, head),
                fmt_m(_get(e, "ade_partial_history_m", head)),
                fmt_m(_get(e, "ade_full_history_m", head)),
            ]
        )
    header = ["model", f"ADE {head} s", "partial history", "full history"]
    return (
        f"\n### Robots with a partial history at {head} s\n\n"
        + markdown_table(header, rows)
        + f"\n{partial} of {total} trajectories start with a gap in the robot's history (no record within the "
        "dataset's `max_gap_s` at some second of the history window: a new robot, the first minutes of a day "
        "or after an outage); every model forecasts them, the models with a history encoder from the part "
        "they have (point estimates, no intervals).\n"
    )


PLAN_COLUMNS = {
    "covers_under_way": "plan covers it, under way",
    "covers_standing": "plan covers it, standing",
    "ends": "plan ends within it",
    "none": "no plan ahead",
}
"""Column of each plan situation (:data:`pincode.eval.plan_situation.PLAN_SITUATIONS`)."""


def plan_section(doc: Mapping, head: int) -> str:
    """ADE at ``head`` s in each plan situation known at the start (known inputs), with counts; empty for an
    evaluation without them."""
    counts = (doc.get("plan_trajectories") or {}).get(str(head))
    if not counts:
        return ""
    rows = []
    for name in model_order(doc):
        e = doc["models"][name]
        split = _get(e, "ade_by_plan_m", head)
        if _get(e, "ade_m", head) is None or split is None:
            continue
        rows.append([_label(doc, name), _cell(doc, name, head), *(fmt_m(split.get(k)) for k in PLAN_COLUMNS)])
    total = doc.get("trajectories", doc["windows"] * doc.get("robots", 0))
    rows.append(["trajectories", str(total), *(str(counts.get(k, 0)) for k in PLAN_COLUMNS)])
    header = ["model", f"ADE {head} s", *PLAN_COLUMNS.values()]
    return (
        f"\n### What the plans known at the start tell, at {head} s\n\n"
        + markdown_table(header, rows)
        + f"\nEach trajectory by what was known at its start: a known plan covers the {head} s (the robot "
        f"under way, or standing: its newest record below {STANDING_BELOW_MPS} m/s), a known plan ends within "
        "them (what the robot does after it was not announced), or no plan lies ahead (parked, idle, or its "
        "next part not issued yet). Point estimates (no intervals).\n"
    )


def render_results(doc: Mapping, *, profile: str, command: str, machine: str, paper: PaperFigures | None = None) -> str:
    """One profile's section of ``docs/results.md`` from an evaluation JSON.

    Args:
        doc: the evaluation JSON (:meth:`~pincode.eval.evaluate.EvalResult.to_json`), optionally with
            ``"uncertainty"`` (intervals) and ``"fleet"`` (Table III).
        profile: the profile name (the heading ``## <profile> profile``).
        command: the command line that produced ``doc`` (shown in a code block).
        machine: the machine, in words (CPU, cores, torch).
        paper: the figures to print beside (default :data:`PAPER`).

    Returns:
        Markdown: the heading, how the numbers were made, Table I, Table II, the curriculum table,
        Table III when ``doc`` has ``"fleet"``, and the moving / standing table.

    Raises:
        DataError: ``doc`` lacks ``dataset``, ``split``, ``windows``, ``horizons_s`` or ``models``.
    """
    _check_doc(doc)
    paper = paper or PAPER
    parts = [
        _intro(doc, profile, command, machine),
        baselines_section(doc, paper),
        ablation_section(doc, paper),
        curriculum_section(doc, paper),
    ]
    if isinstance(doc.get("fleet"), Mapping) and doc["fleet"].get("models"):
        parts.append(fleet_section(doc, paper))
    parts.append(moving_section(doc))
    return "\n".join(parts)


# ---- the file ----------------------------------------------------------------------------------------------
GENERATED = "<!-- generated by `pincode evaluate --tables`: do not edit by hand -->"
_SECTION = re.compile(r"^[A-Za-z0-9_.-]+$")


def _markers(section: str) -> tuple[str, str]:
    return f"<!-- results:{section} begin -->", f"<!-- results:{section} end -->"


def _header(title: str) -> str:
    return (
        f"{title}\n\n{GENERATED}\n\nThis file is regenerated by `pincode evaluate --tables docs/results.md "
        "--profile PROFILE`, which replaces that profile's section (between its `results:PROFILE` markers) "
        "and keeps the others; never edit it by hand.\n"
    )


def section_name(profile: str, doc: Mapping) -> str:
    """The results section of an evaluation: ``PROFILE-deployable`` for known-at-t0 inputs, ``PROFILE`` for logged."""
    return f"{profile}-deployable" if doc.get("controls") == "known" else profile


def write_results(path: Path, section: str, body: str, title: str = "# Results", before: str | None = None) -> Path:
    """Put ``body`` as section ``section`` of the results file at ``path``; other sections are kept.

    The file holds a header and one block per section between ``<!-- results:<section> begin -->`` and
    ``<!-- results:<section> end -->``; an existing block of ``section`` is replaced in place, a new
    one appended (or put before section ``before`` when the file has it). The file is created when
    missing and written atomically.

    Raises:
        ValueError: ``section`` is not a plain name (letters, digits, ``_ . -``) or ``body`` holds a
            results marker.
        DataError: the file's markers of ``section`` are broken (not exactly one begin before one end).
    """
    if not _SECTION.match(section or ""):
        raise ValueError(f"section name {section!r}: use letters, digits, '_', '.' or '-' (a profile name)")
    if "<!-- results:" in body:
        raise ValueError("the section body holds a '<!-- results:' marker; it would break the file's sections")
    path = Path(path)
    begin, end = _markers(section)
    block = f"{begin}\n{body.strip()}\n{end}\n"
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    if GENERATED not in text:
        text = _header(title) + ("\n" + text.lstrip("\n") if text.strip() else "")
    n_begin, n_end = text.count(begin), text.count(end)
    if n_begin == n_end == 0 and before is not None and _markers(before)[0] in text:
        at = text.index(_markers(before)[0])
        text = text[:at] + block + "\n" + text[at:]
    elif n_begin == n_end == 0:
        text = text.rstrip("\n") + "\n\n" + block
    elif n_begin == n_end == 1 and text.index(begin) < text.index(end):
        start, stop = text.index(begin), text.index(end) + len(end)
        stop += 1 if text[stop : stop + 1] == "\n" else 0
        text = text[:start] + block + text[stop:]
    else:
        raise DataError(
            f"{path}: section {section!r} has {n_begin} begin and {n_end} end marker(s) (expected one "
            "begin before one end); fix the markers or delete the file and regenerate it"
        )
    write_text_atomic(path, text)
    return path
