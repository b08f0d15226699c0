"""Flow ``evaluate-and-register``: evaluate, log to MLflow, register, gate, report.

1. ``evaluate-challenger``: the new model and the analytic baselines (unicycle, constant
   velocity) on the dataset's validation windows (``pincode.eval.evaluate``), report folder
   written by ``pincode.eval.report.write_report``; cached on (dataset, model, config, code).
2. ``evaluate-champion``: the current ``champion`` (if any) downloaded from the registry and
   re-evaluated on the *same* windows. Never cached: the champion moves.
3. ``register-challenger``: log the evaluation JSON, report and model to the run; register a
   version of ``pincode-forecaster`` (alias ``challenger``) tagged with the ADEs and provenance.
4. ``gate``: ``pincode.gates.decide`` (fail closed); tags the verdict and reason; moves
   ``champion`` only on ``promote`` (the old one becomes ``previous-champion``).
5. a Markdown artifact ``retrain-report`` with the ADE table and the verdict, linked to the run.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE

from flows.caching import output_checked_key, retry_transient
from flows.train_forecaster import artifact_digest

EVAL_CODE = ("pincode/eval", "pincode/baselines", "pincode/model", "pincode/data/loader.py", "pincode/data/calibration.py")
ANALYTIC = ("unicycle", "calibrated_unicycle", "calibrated_unicycle_per_robot", "constant_velocity")


def _tracker(profile: str):
    from pincode.config import load_section
    from pincode.tracking import Tracker, TrackingConfig

    return Tracker(load_section(profile, "tracking", TrackingConfig))


def _eval_config(profile: str):
    from pincode.config import load_section
    from pincode.eval.config import EvalConfig

    return load_section(profile, "evaluate", EvalConfig)


def gate_config(profile: str):
    from pincode.config import load_section
    from pincode.gates import GateConfig

    return load_section(profile, "gates", GateConfig)


def horizons(profile: str) -> list[int]:
    cfg = _eval_config(profile)
    return sorted(set(cfg.horizons_s) | set(cfg.curriculum_horizons_s) | {gate_config(profile).horizon_s})


def _evaluate(models: dict[str, Any], dataset_path: str, profile: str, aliases: dict[str, str] | None = None,
              label: str = "evaluate windows"):
    """``pincode.eval.evaluate`` of ``models`` at the profile's horizons, with a progress line (windows, ETA)."""
    from pincode.eval.evaluate import dataset_window_s, evaluate
    from pincode.data.loader import open_dataset
    from pincode.progress import Progress

    dataset = open_dataset(dataset_path)
    window_s = dataset_window_s(dataset)
    hs = [h for h in horizons(profile) if h <= window_s]
    cfg = _eval_config(profile)
    n_eval = -(-dataset.n_windows(cfg.split) // cfg.stride)
    progress = Progress(label, total=min(n_eval, cfg.max_windows or n_eval), unit="windows")
    result = evaluate(models, dataset_path, hs, split=cfg.split, config=cfg, aliases=aliases, progress=progress.update)
    progress.close(f"{len(models)} model(s)")
    return result


def _baselines(dataset_path: str, learned: dict[str, str] | None = None) -> dict[str, Any]:
    """The analytic baselines (the calibrated ones fitted on the dataset's train days), and the learned
    ones loaded from their artifact folders (scored up to the horizon each was trained for)."""
    from pincode.baselines.artifact import load_baseline
    from pincode.baselines.registry import analytic_baseline
    from pincode.data.loader import open_dataset

    dataset = open_dataset(dataset_path)
    models: dict[str, Any] = {name: analytic_baseline(name, dataset=dataset) for name in ANALYTIC}
    for name, folder in sorted((learned or {}).items()):
        models[name] = load_baseline(folder)
        trained = json.loads((Path(folder) / "config.json").read_text(encoding="utf-8")).get("trained") or {}
        if trained.get("horizon_s"):
            models[name].trained_horizon_s = int(trained["horizon_s"])
    return models


def _challenger_parts(p: dict[str, Any]) -> Any:
    learned = {name: artifact_digest(folder) for name, folder in sorted((p.get("learned") or {}).items())}
    return (p["dataset_id"], artifact_digest(p["model_dir"]), str(Path(p["out_dir"]).resolve()), _eval_config(p["profile"]),
            horizons(p["profile"]), learned)


@task(name="evaluate-challenger", cache_key_fn=output_checked_key(_challenger_parts, *EVAL_CODE), persist_result=True, result_serializer="json",
      retries=1, retry_delay_seconds=[5], retry_condition_fn=retry_transient)
def evaluate_challenger(dataset_path: str, dataset_id: str, model_dir: str, out_dir: str, profile: str,
                        learned: dict[str, str] | None = None) -> dict[str, Any]:
    """Evaluate the new model beside the analytic baselines and the ``learned`` ones (name -> artifact
    folder); writes ``out_dir`` (report + JSON)."""
    from pincode.eval.report import write_report
    from pincode.model.artifact import load_artifact

    model = load_artifact(model_dir)
    name = f"pincode_{model.config.layout}"
    result = _evaluate({name: model, **_baselines(dataset_path, learned)}, dataset_path, profile, aliases={"pincode": name},
                       label="evaluate challenger")
    written = write_report(result, out_dir, _eval_config(profile).histogram_horizon_s)
    return {"json": str(written["evaluation.json"]), "report_dir": out_dir, "outputs": [str(written["evaluation.json"])]}


@task(name="evaluate-champion", cache_policy=NO_CACHE, retries=2, retry_delay_seconds=[2, 10], retry_condition_fn=retry_transient)
def evaluate_champion(dataset_path: str, out_dir: str, profile: str) -> dict[str, Any] | None:
    """Re-evaluate the registry's ``champion`` on the same windows; None before the first champion.

    A champion that cannot be loaded or evaluated (other layout, corrupt artifact) is reported with
    ``"error"`` and no numbers, so the gate fails closed; transient errors are raised (and retried).
    """
    from flows.caching import is_transient
    from pincode.model.artifact import load_artifact

    tracker = _tracker(profile)
    champ = tracker.champion()
    if champ is None:
        return None
    try:
        folder = tracker.download_forecaster(champ.version, Path(out_dir) / f"champion-v{champ.version}")
        result = _evaluate({"champion": load_artifact(folder)}, dataset_path, profile, label="evaluate champion")
    except Exception as exc:  # noqa: BLE001 - any failure to re-evaluate must fail the gate closed
        if is_transient(exc):
            raise
        get_run_logger().warning("champion v%s could not be re-evaluated: %s", champ.version, exc)
        return {"version": champ.version, "json": None, "dataset_id": None, "error": f"{type(exc).__name__}: {exc}"[:500]}
    path = result.save_json(Path(out_dir) / f"champion-v{champ.version}.json")
    return {"version": champ.version, "json": str(path), "dataset_id": result.dataset}


def _champion_report(champion: dict[str, Any] | None) -> dict[str, Any] | None:
    if champion is None or not champion.get("json"):
        return None
    return json.loads(Path(champion["json"]).read_text())


def version_tags(report: dict[str, Any], champion: dict[str, Any] | None, gate_h: int) -> dict[str, str]:
    """Registry tags: ADE per horizon of ``pincode``, the unicycle's, the champion's, the dataset id."""
    tags: dict[str, str] = {"dataset_id": str(report.get("dataset")), "windows": str(report.get("windows"))}
    models = report.get("models", {})
    tags["split"] = str(report.get("split"))
    tags["split_days"] = ",".join(report.get("split_days") or [])
    for name, prefix in (("pincode", "ade_m"), ("unicycle", "unicycle_ade_m"),
                         ("calibrated_unicycle", "calibrated_unicycle_ade_m"),
                         ("calibrated_unicycle_per_robot", "calibrated_unicycle_per_robot_ade_m")):
        for h, v in (models.get(name, {}).get("ade_m") or {}).items():
            tags[f"{prefix}.{h}s"] = str(v)
        for h, (lo, hi) in (models.get(name, {}).get("ade_ci_m") or {}).items():
            tags[f"{prefix}_ci.{h}s"] = f"{lo:.4f},{hi:.4f}"
    for h, r in (models.get("pincode", {}).get("ratio_to_reference") or {}).items():
        tags[f"ratio_to_unicycle.{h}s"] = str(r)
    if champion is not None:
        cj = _champion_report(champion)
        for h, v in ((cj or {}).get("models", {}).get("champion", {}).get("ade_m") or {}).items():
            tags[f"champion_ade_m.{h}s"] = str(v)
        tags["champion_version"] = champion["version"]
        if champion.get("error"):
            tags["champion_error"] = champion["error"]
    return tags


@task(name="register-challenger", cache_policy=NO_CACHE, retries=2, retry_delay_seconds=[2, 10], retry_condition_fn=retry_transient)
def register_challenger(run_id: str, model_dir: str, evaluation: dict[str, Any], champion: dict[str, Any] | None,
                        dataset_id: str, profile: str) -> str:
    """Log evaluation and model to run ``run_id``, register a version (alias ``challenger``); its number."""
    from pincode.forecast.pyfunc import log_forecaster
    from pincode.tracking import git_commit

    tracker = _tracker(profile)
    report = json.loads(Path(evaluation["json"]).read_text())
    files = [p for p in Path(evaluation["report_dir"]).iterdir() if p.is_file() and p.name != "evaluation.json"]
    tracker.log_evaluation(run_id, report, files)
    uri = log_forecaster(tracker, run_id, model_dir)
    tags = version_tags(report, champion, gate_config(profile).horizon_s)
    tags.update({"git_commit": git_commit(), "dataset_id": dataset_id, "run_id": run_id})
    return tracker.register(uri, run_id, tags)


@task(name="gate", cache_policy=NO_CACHE, retries=2, retry_delay_seconds=[2, 10], retry_condition_fn=retry_transient)
def gate(version: str, evaluation: dict[str, Any], champion: dict[str, Any] | None, profile: str) -> dict[str, Any]:
    """Decide with ``pincode.gates.decide``; tag the version; promote on ``promote``. Fails closed."""
    from pincode.gates import GateEvidence, ade_at, decide, reference_ade

    cfg = gate_config(profile)
    h = cfg.horizon_s
    report = json.loads(Path(evaluation["json"]).read_text())
    champ_ade = champ_ds = None
    cj = _champion_report(champion)
    if champion is not None and cj is not None:
        champ_ade, champ_ds = ade_at(cj, "champion", h), champion["dataset_id"]
    ref_name, ref_ade = reference_ade(report, cfg)
    evidence = GateEvidence(dataset_id=str(report.get("dataset")), challenger_ade_m=ade_at(report, "pincode", h),
                            unicycle_ade_m=ref_ade, reference=ref_name,
                            champion_version=champion["version"] if champion else None,
                            champion_ade_m=champ_ade, champion_dataset_id=champ_ds)
    decision = decide(evidence, cfg)
    if champion is not None and champion.get("error") and not decision.promote:
        decision = dataclasses.replace(decision, reason=f"{decision.reason} (re-evaluation failed: {champion['error']})")
    tracker = _tracker(profile)
    tags = decision.tags()
    tags.update({"gate.horizon_s": str(h), "gate.max_ade_m": str(cfg.max_ade_m),
                 "gate.unicycle_margin": str(cfg.unicycle_margin), "gate.champion_margin": str(cfg.champion_margin),
                 "gate.reference": ref_name, "gate.split": str(report.get("split"))})
    tracker.tag_version(version, tags)
    previous = tracker.promote(version, decision.reason, by="gate") if decision.promote else None
    champion_now = tracker.aliases().get("champion")
    run_id = tracker.version(version).run_id
    if run_id:
        tracker.set_run_tags(run_id, tags)
    return {"verdict": decision.verdict, "reason": decision.reason, "version": version, "champion": champion_now,
            "previous_champion": previous, "challenger_ade_m": evidence.challenger_ade_m,
            "unicycle_ade_m": evidence.unicycle_ade_m, "champion_ade_m": champ_ade}


def ade_table(report: dict[str, Any], champion: dict[str, Any] | None) -> tuple[list[int], dict[str, dict[str, float]]]:
    """Horizons and ``model -> {horizon: ADE}`` for the report (champion included when re-evaluated)."""
    hs = [int(h) for h in report.get("horizons_s", [])]
    rows = {name: {str(h): m.get("ade_m", {}).get(str(h)) for h in hs} for name, m in report.get("models", {}).items()
            if not m.get("alias_of")}
    for name, m in report.get("models", {}).items():
        for h, ci in (m.get("ade_ci_m") or {}).items():
            if name in rows:
                rows[name][f"{h}_ci"] = ci
    cj = _champion_report(champion)
    if champion is not None and cj is not None:
        rows[f"champion v{champion['version']}"] = {str(h): cj["models"]["champion"]["ade_m"].get(str(h)) for h in hs}
    return hs, rows


def markdown_report(month: str | None, report: dict[str, Any], champion: dict[str, Any] | None, decision: dict[str, Any],
                    run_url: str | None, selection: str | None = None) -> str:
    """The Markdown shown as the Prefect artifact and printed by ``make demo``.

    ``selection``: why this stage is the run's model (``pincode.train.selection``), when known.
    """
    hs, rows = ade_table(report, champion)
    head = "| model | " + " | ".join(f"ADE@{h}s [m]" for h in hs) + " |"
    lines = [f"# Monthly retrain {month or ''}".rstrip(), "",
             f"Dataset `{report.get('dataset')}`, {report.get('windows')} windows of the `{report.get('split')}` "
             f"split (days {', '.join(report.get('split_days') or []) or 'n/a'}; held out from training and from "
             "every choice when `test`)."]
    unc = report.get("uncertainty")
    if unc:
        lines += ["", f"Brackets: {unc['level']:.0%} interval, {unc['method']} over {unc['n_blocks']} {unc['blocks']} "
                      f"blocks."]
    if selection:
        lines += ["", f"Model of this run: {selection}."]
    lines += ["", head, "|" + "---|" * (len(hs) + 1)]
    for name, per in rows.items():
        cells = [("-" if per.get(str(h)) is None else f"{per[str(h)]:.3f}"
                  + (f" [{per[f'{h}_ci'][0]:.3f}, {per[f'{h}_ci'][1]:.3f}]" if per.get(f"{h}_ci") else "")) for h in hs]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", f"**Verdict: {decision['verdict']}** for version {decision['version']}: {decision['reason']}", "",
              f"Champion now: version {decision['champion'] or 'none'}."]
    if run_url:
        lines += ["", f"MLflow run: [{run_url}]({run_url})"]
    return "\n".join(lines) + "\n"


@task(name="retrain-report", cache_policy=NO_CACHE)
def publish_report(markdown: str, out_dir: str) -> str:
    """Create the ``retrain-report`` Markdown artifact and write it to ``out_dir/retrain_report.md``."""
    from prefect.artifacts import create_markdown_artifact

    from pincode.atomic import write_text_atomic

    path = Path(out_dir) / "retrain_report.md"
    write_text_atomic(path, markdown)
    create_markdown_artifact(key="retrain-report", markdown=markdown, description="ADE table and gate verdict")
    return str(path)


def run_url(profile: str, run_id: str) -> str | None:
    tracker = _tracker(profile)
    if not tracker.uri.startswith("http"):
        return None
    return f"{tracker.uri.rstrip('/')}/#/experiments/{tracker.experiment_id}/runs/{run_id}"


@flow(name="evaluate-and-register", log_prints=True)
def evaluate_and_register(run_id: str, dataset_path: str, dataset_id: str, model_dir: str, out_dir: str,
                          profile: str = "demo", month: str | None = None, selection: str | None = None,
                          learned: dict[str, str] | None = None) -> dict[str, Any]:
    """Evaluate the new model, register it as ``challenger`` and gate it; returns the decision and report.

    ``selection`` (why this training stage is the model) goes into the report; ``learned``
    (baseline name -> artifact folder) are evaluated beside the analytic baselines.
    """
    logger = get_run_logger()
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    evaluation = evaluate_challenger(dataset_path, dataset_id, model_dir, str(Path(out_dir) / "report"), profile, learned)
    champion = evaluate_champion(dataset_path, out_dir, profile)
    version = register_challenger(run_id, model_dir, evaluation, champion, dataset_id, profile)
    decision = gate(version, evaluation, champion, profile)
    report = json.loads(Path(evaluation["json"]).read_text())
    markdown = markdown_report(month, report, champion, decision, run_url(profile, run_id), selection)
    path = publish_report(markdown, out_dir)
    _tracker(profile).log_artifact(run_id, path, "evaluation")
    logger.info("gate: %s (%s); champion now %s", decision["verdict"], decision["reason"], decision["champion"])
    return {**decision, "report": path, "markdown": markdown, "run_id": run_id}
