"""The evaluation report: the paper's tables as Markdown and its figures as PNG, in one folder.

``REPORT/``::

    report.md                 everything below, with the figures inline
    table_baselines.md        Table I: every model's ADE at 5/10/60 s, FDE at 60 s, parameters
    table_ablation.md         Table II: goal controls x physics (pincode, pincode_no_physics, node_no_controls)
    table_curriculum.md       PINCoDE vs the unicycle at every horizon (ratio, gain)
    table_moving.md           ADE of moving vs standing robots, heading error
    table_distribution.md     per-trajectory ADE quantiles
    trajectories.png          a few validation windows: truth, PINCoDE, unicycle, heading arrows
    ade_vs_horizon.png        ADE against horizon for each model
    error_histogram.png       per-trajectory ADE distribution
    evaluation.json           the evaluation JSON (DESIGN §6; with a fleet evaluation its "fleet" key)
    table_fleet.md            with a fleet evaluation: paper Table III (10 robots, 100 zero-shot, 100 fine-tuned)
    table_plans.md            with plans: forecasts from planned vs logged controls on the fleet windows

A table has one row per model evaluated (models absent from a table's scope are left out).

The retrain report of the monthly flow is built here too: :func:`version_tags` (the registry tags of a
challenger) and :func:`markdown_report` (the ADE table and the gate's verdict, the Prefect artifact).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pincode.core.atomic import write_text_atomic
from pincode.eval.evaluate import EvalResult
from pincode.forecast.fleet import FINETUNED, FleetResult, moving_fraction
from pincode.registry.gates import champion_report
from pincode.report.plots import plot_ade_vs_horizon, plot_error_histogram, plot_trajectories

ABLATION = {  # name -> (goal controls, physics)
    "node_no_controls": (False, True),
    "pincode_no_physics": (True, False),
}
TABLE_HORIZONS = (5, 10, 60)


def main_model(result: EvalResult) -> str | None:
    """The model the report calls PINCoDE: the ``pincode`` alias, else the first full PINCoDE model."""
    if "pincode" in result.aliases and result.aliases["pincode"] in result.models:
        return result.aliases["pincode"]
    if "pincode" in result.models:
        return "pincode"
    for name in result.models:
        if name.startswith("pincode_") and name not in ABLATION:
            return name
    return None


def _m(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f} m"


def params_label(n: int | None) -> str:
    """``1.13M`` / ``13.6k`` / ``-``: a parameter count for a table cell."""
    if n is None:
        return "-"
    return f"{n / 1e6:.2f}M" if n >= 1e6 else f"{n / 1e3:.1f}k"


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table (header row, separator, one row per list of cells)."""
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _table_horizons(result: EvalResult) -> tuple[int, ...]:
    shown = tuple(h for h in TABLE_HORIZONS if h in result.horizons_s)
    return shown or result.horizons_s[: min(3, len(result.horizons_s))]


def baselines_table(result: EvalResult) -> str:
    """Table I: ADE per table horizon, FDE at the longest of them, parameters, ratio to PINCoDE."""
    hs = _table_horizons(result)
    last = hs[-1]
    main = main_model(result)
    ref = result.models[main].metrics[last].ade_m if main else None
    header = ["model"] + [f"ADE ({h} s)" for h in hs] + [f"FDE ({last} s)", "#params", f"ADE {last} s / PINCoDE"]
    rows = []
    for name, res in result.models.items():
        scored = last in res.metrics  # a learned baseline is scored only up to its training horizon
        ratio = "-" if not ref or not scored else f"{res.metrics[last].ade_m / ref:.2f}x"
        label = f"**{name}**" if name == main else name
        rows.append(
            [label]
            + [_m(res.metrics[h].ade_m if h in res.metrics else None) for h in hs]
            + [_m(res.metrics[last].fde_m if scored else None), params_label(res.params), ratio]
        )
    return markdown_table(header, rows)


def ablation_table(result: EvalResult) -> str:
    """Table II: goal controls x physics for the PINCoDE variants present."""
    hs = _table_horizons(result)
    main = main_model(result)
    variants = [(n, *ABLATION[n]) for n in ABLATION if n in result.models]
    if main:
        variants.append((main, True, True))
    rows = [
        [name, "yes" if c else "no", "yes" if p else "no"] + [_m(result.models[name].metrics[h].ade_m) for h in hs]
        for name, c, p in variants
    ]
    return markdown_table(["model", "goal controls", "physics"] + [f"ADE ({h} s)" for h in hs], rows)


def curriculum_table(result: EvalResult) -> str:
    """PINCoDE against the unicycle at every horizon: ADE, unicycle / PINCoDE and the gain in percent."""
    main = main_model(result)
    if main is None or "unicycle" not in result.models:
        return "PINCoDE and the unicycle are both needed for this table.\n"
    rows = []
    for h in result.horizons_s:
        a, u = result.models[main].metrics[h].ade_m, result.models["unicycle"].metrics[h].ade_m
        rows.append(
            [f"{h} s", _m(a), _m(u), f"{u / a:.2f}x" if a > 0 else "-", f"{100 * (u - a) / u:.1f}%" if u > 0 else "-"]
        )
    return markdown_table(["horizon", f"{main} ADE", "unicycle ADE", "unicycle / PINCoDE", "gain"], rows)


def moving_table(result: EvalResult, horizon_s: int) -> str:
    """ADE of moving and standing robots and the heading error at ``horizon_s``, per model."""
    rows = []
    for name, res in result.models.items():
        if horizon_s not in res.metrics:
            continue
        m = res.metrics[horizon_s]
        rows.append(
            [
                name,
                _m(m.ade_m),
                _m(m.ade_moving_m),
                _m(m.ade_standing_m),
                f"{m.moving}/{m.moving + m.standing}",
                f"{m.heading_rad:.3f} rad",
            ]
        )
    return markdown_table(
        ["model", f"ADE ({horizon_s} s)", "moving", "standing", "moving trajectories", "heading error"], rows
    )


def distribution_table(result: EvalResult, horizon_s: int) -> str:
    """Per-trajectory ADE quantiles at ``horizon_s``, per model."""
    rows = []
    for name, res in result.models.items():
        if horizon_s not in res.metrics:
            continue
        q = res.metrics[horizon_s].quantiles()
        rows.append([name] + [_m(q.get(k)) for k in ("p50", "p90", "p99", "max")])
    return markdown_table(["model", "median", "p90", "p99", "max"], rows)


def _pct(fractions: dict[str, float]) -> str:
    return ", ".join(f"{h} s {100 * f:.0f} %" for h, f in fractions.items())


def fleet_table(fleet: FleetResult, ten: EvalResult | None = None) -> str:
    """Paper Table III: ADE at 5/10/60 s of each layout on 10-robot windows (``ten``), zero-shot and
    fine-tuned on the fleet's windows, and the unicycle on the same windows; the moving share stated."""
    logged = fleet.logged
    hs = [h for h in TABLE_HORIZONS if h in logged.horizons_s] or list(logged.horizons_s)
    ten_hs = [h for h in hs if ten is not None and h in ten.horizons_s]
    ten_robots = ten.robots if ten is not None else 10
    ten_models = ten.models if ten is not None else {}  # only read for ten_hs, empty without ten
    bases = [n for n in logged.models if not n.endswith(FINETUNED)]
    header = (
        ["model"]
        + [f"{ten_robots} robots @{h}s" for h in ten_hs]
        + [f"{logged.robots} zero-shot @{h}s" for h in hs]
        + [f"{logged.robots} fine-tuned @{h}s" for h in hs]
        + ([f"{ten_robots} moving only @{hs[-1]}s"] if hs[-1] in ten_hs else [])
        + [f"{logged.robots} moving only @{hs[-1]}s"]
    )
    rows = []
    for name in bases:
        row = [name]
        row += [_m(ten_models[name].metrics[h].ade_m) if name in ten_models else "-" for h in ten_hs]
        row += [_m(logged.models[name].metrics[h].ade_m) for h in hs]
        tuned = logged.models.get(name + FINETUNED)
        row += [_m(tuned.metrics[h].ade_m) if tuned else "-" for h in hs]
        if hs[-1] in ten_hs:
            row.append(_m(ten_models[name].metrics[hs[-1]].ade_moving_m) if name in ten_models else "-")
        best = tuned or logged.models[name]
        row.append(_m(best.metrics[hs[-1]].ade_moving_m))
        rows.append(row)
    text = markdown_table(header, rows)
    text += (
        f"\nFleet windows: {logged.windows} x {logged.robots} robots (dataset `{logged.dataset}`, split "
        f"`{logged.split}`); moving robots (farther than {logged.moving_threshold_m} m from the start): "
        f"{_pct(moving_fraction(logged))}."
    )
    if ten is not None:
        text += f" 10-robot windows: {ten.windows} x {ten.robots} robots, moving {_pct(moving_fraction(ten))}."
    if fleet.group_size:
        text += (
            f" The joint model runs each window in {fleet.groups_per_window} balanced spatial groups of "
            f"{fleet.group_size} robots (initial positions); per_robot takes all {logged.robots} robots in one "
            "call. '100 moving only' is the fine-tuned model where there is one."
        )
    seconds = {n: r.seconds / max(logged.windows, 1) for n, r in logged.models.items() if n != "unicycle"}
    if seconds:
        text += (
            " Forecast time per fleet window (batched): "
            + ", ".join(f"{n} {s * 1e3:.0f} ms" for n, s in seconds.items())
            + "."
        )
    return text + "\n"


def plans_table(fleet: FleetResult) -> str:
    """ADE of forecasts from the logged controls against forecasts from plan-derived ones (same windows, truth)."""
    if not fleet.planned:
        return ""
    logged = fleet.logged
    hs = [h for h in TABLE_HORIZONS if h in logged.horizons_s] or list(logged.horizons_s)
    header = ["model", "controls"] + [f"ADE@{h}s" for h in hs] + [f"moving ADE@{hs[-1]}s"]
    rows = []
    for name in next(iter(fleet.planned.values())).models:
        for label, res in [("logged", logged)] + list(fleet.planned.items()):
            m = res.models[name].metrics
            rows.append([name, label] + [_m(m[h].ade_m) for h in hs] + [_m(m[hs[-1]].ade_moving_m)])
    cover = (
        ""
        if not fleet.plan_coverage
        else (
            " Share of (window, robot) pairs the plan moves within the horizon: "
            + ", ".join(f"{r} {100 * c:.0f} %" for r, c in fleet.plan_coverage.items())
            + " (a robot without a plan leg there stands; the constant reading also crawls through long idle legs)."
        )
    )
    return (
        markdown_table(header, rows) + "\n`plan_rest`: each leg waits, rotates in place and drives rest to rest "
        "(trapezoidal profiles, `PlanKinematics`); `plan_constant`: constant speed and turn rate over each leg. "
        "Truth and initial poses are the logged ones." + cover + "\n"
    )


def write_report(
    result: EvalResult, out_dir: str | Path, histogram_horizon_s: int = 60, fleet: FleetResult | None = None
) -> dict[str, Path]:
    """Write the report folder; returns ``{file name: path}`` of everything written.

    With ``fleet`` (:func:`pincode.forecast.fleet.evaluate_fleet`) it adds Table III and, when plans were
    evaluated, the planned-vs-logged table, and the JSON gets a ``fleet`` key.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    hist_h = histogram_horizon_s if histogram_horizon_s in result.horizons_s else max(result.horizons_s)
    main = main_model(result)
    tables = {
        "table_baselines.md": ("Baselines (paper Table I)", baselines_table(result)),
        "table_ablation.md": ("Ablation (paper Table II)", ablation_table(result)),
        "table_curriculum.md": (
            "PINCoDE vs unicycle over the horizon (paper Fig. curriculum)",
            curriculum_table(result),
        ),
        "table_moving.md": (f"Moving vs standing robots at {hist_h} s", moving_table(result, hist_h)),
        "table_distribution.md": (f"Per-trajectory ADE at {hist_h} s", distribution_table(result, hist_h)),
    }
    if fleet is not None:
        tables["table_fleet.md"] = (
            f"{fleet.logged.robots} robots: zero-shot and fine-tuned (paper Table III)",
            fleet_table(fleet, result),
        )
        if fleet.planned:
            tables["table_plans.md"] = (
                f"Planned vs logged controls ({fleet.logged.robots}-robot windows)",
                plans_table(fleet),
            )
    written: dict[str, Path] = {}
    for fname, (_, text) in tables.items():
        written[fname] = out / fname
        write_text_atomic(out / fname, text)

    figures: dict[str, str] = {}
    ade_by_model = {n: {h: m.ade_m for h, m in r.metrics.items()} for n, r in result.models.items()}
    written["ade_vs_horizon.png"] = plot_ade_vs_horizon(ade_by_model, out / "ade_vs_horizon.png")
    figures["ade_vs_horizon.png"] = "ADE against horizon"
    drawn = [n for n in (main, "unicycle") if n is not None and n in result.models]
    if not drawn:
        drawn = list(result.models)[:2]
    errors = {n: result.models[n].metrics[hist_h].trajectory_ade_m for n in drawn if hist_h in result.models[n].metrics}
    written["error_histogram.png"] = plot_error_histogram(errors, hist_h, out / "error_histogram.png")
    figures["error_histogram.png"] = f"Per-trajectory ADE at {hist_h} s"
    ex = result.examples
    if ex is not None and ex.truth.shape[0] > 0:
        preds = {n: ex.predictions[n] for n in drawn if n in ex.predictions}
        written["trajectories.png"] = plot_trajectories(
            ex.truth, preds, out / "trajectories.png", ex.window_id, dt_s=result.dt_s
        )
        figures["trajectories.png"] = f"Validation windows over {max(result.horizons_s)} s: ground truth, " + ", ".join(
            preds
        )

    doc = result.to_json()
    if fleet is not None:
        doc["fleet"] = fleet.to_json()
    write_text_atomic(out / "evaluation.json", json.dumps(doc, indent=2) + "\n")
    written["evaluation.json"] = out / "evaluation.json"
    lines = [
        "# Evaluation report",
        "",
        f"Dataset `{result.dataset}`, split `{result.split}`: {result.windows} windows x {result.robots} robots "
        f"(the same windows, horizons and controls for every model). Horizons: "
        f"{', '.join(f'{h} s' for h in result.horizons_s)}. PINCoDE here is `{main or 'absent'}`. "
        "ADE averages the position error over t = 1..H; FDE is the error at t = H; shorter horizons read "
        "the prefix of the longest forecast.",
        "",
    ]
    for title, text in tables.values():
        lines += [f"## {title}", "", text]
    for fname, caption in figures.items():
        lines += [f"## {caption}", "", f"![{caption}]({fname})", ""]
    write_text_atomic(out / "report.md", "\n".join(lines))
    written["report.md"] = out / "report.md"
    return written


# The retrain report: the registry tags and the Markdown of one monthly retrain (flow evaluate-and-register).

TAGGED = (
    ("pincode", "ade_m"),
    ("unicycle", "unicycle_ade_m"),
    ("calibrated_unicycle", "calibrated_unicycle_ade_m"),
    ("calibrated_unicycle_per_robot", "calibrated_unicycle_per_robot_ade_m"),
)
"""Models whose ADEs (and intervals) become version tags, with the tag prefix of each."""


def version_tags(report: dict[str, Any], champion: dict[str, Any] | None) -> dict[str, str]:
    """Registry tags of a challenger: ADE (and interval) per horizon of ``pincode`` and the reference
    baselines, its ratio to the unicycle, the champion's re-evaluated ADEs, the dataset and split.

    ``champion``: ``{"version", "json", "dataset_id"[, "error"]}`` of the re-evaluation, or None.
    """
    tags: dict[str, str] = {"dataset_id": str(report.get("dataset")), "windows": str(report.get("windows"))}
    models = report.get("models", {})
    tags["split"] = str(report.get("split"))
    tags["split_days"] = ",".join(report.get("split_days") or [])
    tags["controls"] = str(report.get("controls", "logged"))  # known at the start, or logged (hindsight)
    if report.get("plan_coverage") is not None:
        tags["plan_coverage"] = f"{report['plan_coverage']:.4f}"
    for name, prefix in TAGGED:
        for h, v in (models.get(name, {}).get("ade_m") or {}).items():
            tags[f"{prefix}.{h}s"] = str(v)
        for h, (lo, hi) in (models.get(name, {}).get("ade_ci_m") or {}).items():
            tags[f"{prefix}_ci.{h}s"] = f"{lo:.4f},{hi:.4f}"
    for h, r in (models.get("pincode", {}).get("ratio_to_reference") or {}).items():
        tags[f"ratio_to_unicycle.{h}s"] = str(r)
    if champion is not None:
        doc = champion_report(champion)
        for h, v in ((doc or {}).get("models", {}).get("champion", {}).get("ade_m") or {}).items():
            tags[f"champion_ade_m.{h}s"] = str(v)
        tags["champion_version"] = champion["version"]
        if champion.get("error"):
            tags["champion_error"] = champion["error"]
    return tags


def ade_table(report: dict[str, Any], champion: dict[str, Any] | None) -> tuple[list[int], dict[str, dict[str, Any]]]:
    """Horizons and ``model -> {"<h>": ADE, "<h>_ci": [lo, hi]}`` of the retrain report (the champion's row
    included when it was re-evaluated; alias rows left out)."""
    hs = [int(h) for h in report.get("horizons_s", [])]
    rows: dict[str, dict[str, Any]] = {
        name: {str(h): m.get("ade_m", {}).get(str(h)) for h in hs}
        for name, m in report.get("models", {}).items()
        if not m.get("alias_of")
    }
    for name, m in report.get("models", {}).items():
        for h, ci in (m.get("ade_ci_m") or {}).items():
            if name in rows:
                rows[name][f"{h}_ci"] = ci
    doc = champion_report(champion)
    if champion is not None and doc is not None:
        rows[f"champion v{champion['version']}"] = {str(h): doc["models"]["champion"]["ade_m"].get(str(h)) for h in hs}
    return hs, rows


def markdown_report(
    month: str | None,
    report: dict[str, Any],
    champion: dict[str, Any] | None,
    decision: dict[str, Any],
    run_url: str | None,
    selection: str | None = None,
    health: dict[str, Any] | None = None,
) -> str:
    """The Markdown of a retrain: the ADE table with intervals, the verdict, the champion now, the
    "Data health" table (when ``health`` is given) and the run's link.

    ``decision``: ``{"verdict", "version", "reason", "champion"}`` of the gate; ``selection``: why this
    training stage is the run's model (``pincode.train.selection``), when known; ``health``: the
    month's :func:`pincode.data.health.month_health` document.
    """
    hs, rows = ade_table(report, champion)
    head = "| model | " + " | ".join(f"ADE@{h}s [m]" for h in hs) + " |"
    lines = [
        f"# Monthly retrain {month or ''}".rstrip(),
        "",
        f"Dataset `{report.get('dataset')}`, {report.get('windows')} windows of the `{report.get('split')}` "
        f"split (days {', '.join(report.get('split_days') or []) or 'n/a'}; held out from training and from "
        "every choice when `test`).",
    ]
    unc = report.get("uncertainty")
    if unc:
        lines += [
            "",
            f"Brackets: {unc['level']:.0%} interval, {unc['method']} over {unc['n_blocks']} {unc['blocks']} blocks.",
        ]
    if selection:
        lines += ["", f"Model of this run: {selection}."]
    lines += ["", head, "|" + "---|" * (len(hs) + 1)]
    for name, per in rows.items():
        cells = [
            (
                "-"
                if per.get(str(h)) is None
                else f"{per[str(h)]:.3f}"
                + (f" [{per[f'{h}_ci'][0]:.3f}, {per[f'{h}_ci'][1]:.3f}]" if per.get(f"{h}_ci") else "")
            )
            for h in hs
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"**Verdict: {decision['verdict']}** for version {decision['version']}: {decision['reason']}",
        "",
        f"Champion now: version {decision['champion'] or 'none'}.",
    ]
    if health is not None:
        lines += ["", health_markdown(health).rstrip("\n")]
    if run_url:
        lines += ["", f"MLflow run: [{run_url}]({run_url})"]
    return "\n".join(lines) + "\n"


def health_markdown(health: dict[str, Any]) -> str:
    """The retrain report's "Data health" section: a figure / value table (:func:`pincode.data.health.health_rows`)."""
    from pincode.data.health import health_rows

    rows = [[r["figure"], r["value"]] for r in health_rows(health)]
    return "## Data health\n\n" + markdown_table(["figure", "value"], rows)
