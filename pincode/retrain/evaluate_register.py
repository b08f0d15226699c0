"""The retrain's evaluation: the challenger beside every baseline, and the champion on the same windows.

What the flow ``evaluate-and-register`` runs, one function per task, free of Prefect:

- :func:`evaluate_challenger`: the new model, the analytic baselines (their calibrations fitted on the
  dataset's train days) and the learned baselines trained in the run, on the profile's split, with a
  progress line; writes the report folder (:func:`pincode.report.evaluation_report.write_report`);
- :func:`evaluate_champion`: the registry's champion, downloaded to a folder, on the same windows;
- :func:`register_challenger`: the evaluation and the model logged to the run, a version registered;
- :func:`gate_challenger`: the gate's verdict (:func:`pincode.registry.gates.judge`) tagged and, on promote, applied.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Mapping

from pincode.eval.config import EvalConfig


def evaluate_models(
    models: Mapping[str, Any],
    dataset_path: str | Path,
    config: EvalConfig,
    horizons_s: list[int],
    aliases: dict[str, str] | None = None,
    label: str = "evaluate windows",
):
    """:func:`pincode.eval.evaluate.evaluate` of ``models`` at the ``horizons_s`` the dataset's windows hold,
    on ``config.split``, with a progress line (windows, ETA); the ``EvalResult``."""
    from pincode.core.progress import Progress
    from pincode.data.loader import open_dataset
    from pincode.eval.evaluate import dataset_window_s, evaluate

    dataset = open_dataset(dataset_path)
    window_s = dataset_window_s(dataset)
    hs = [h for h in horizons_s if h <= window_s]
    n_eval = -(-dataset.n_windows(config.split) // config.stride)
    progress = Progress(label, total=min(n_eval, config.max_windows or n_eval), unit="windows")
    result = evaluate(
        dict(models), dataset_path, hs, split=config.split, config=config, aliases=aliases, progress=progress.update
    )
    progress.close(f"{len(models)} model(s)")
    return result


def baselines_for(dataset_path: str | Path, learned: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Every analytic baseline (``pincode.baselines.registry.ANALYTIC``; the calibrated ones fitted on the
    dataset's train days) and the learned ones (name -> artifact folder) loaded from their folders, each
    scored up to the horizon it was trained for."""
    from pincode.baselines.artifact import load_baseline
    from pincode.baselines.registry import ANALYTIC, analytic_baseline
    from pincode.data.loader import open_dataset

    dataset = open_dataset(dataset_path)
    models: dict[str, Any] = {name: analytic_baseline(name, dataset=dataset) for name in ANALYTIC}
    for name, folder in sorted((learned or {}).items()):
        models[name] = load_baseline(folder)
        trained = json.loads((Path(folder) / "config.json").read_text(encoding="utf-8")).get("trained") or {}
        if trained.get("horizon_s"):
            models[name].trained_horizon_s = int(trained["horizon_s"])
    return models


def evaluate_challenger(
    dataset_path: str | Path,
    model_dir: str | Path,
    out_dir: str | Path,
    config: EvalConfig,
    horizons_s: list[int],
    learned: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Evaluate the model in ``model_dir`` (reported as ``pincode``) beside :func:`baselines_for`; write the
    report folder ``out_dir``. Returns ``{"json": evaluation.json path, "report_dir", "outputs": [json]}``."""
    from pincode.model.artifact import load_artifact
    from pincode.report.evaluation_report import write_report

    model = load_artifact(model_dir)
    name = f"pincode_{model.config.layout}"
    result = evaluate_models(
        {name: model, **baselines_for(dataset_path, learned)},
        dataset_path,
        config,
        horizons_s,
        aliases={"pincode": name},
        label="evaluate challenger",
    )
    written = write_report(result, out_dir, config.histogram_horizon_s)
    return {
        "json": str(written["evaluation.json"]),
        "report_dir": str(out_dir),
        "outputs": [str(written["evaluation.json"])],
    }


def evaluate_champion(
    download: Callable[[Path], Path],
    version: str,
    dataset_path: str | Path,
    out_dir: str | Path,
    config: EvalConfig,
    horizons_s: list[int],
) -> dict[str, Any]:
    """Re-evaluate champion ``version`` on the same windows as the challenger.

    ``download(folder) -> folder`` fetches its artifact (``Tracker.download_forecaster``); the result is
    saved as ``out_dir/champion-v<version>.json``. Returns ``{"version", "json", "dataset_id"}``; any
    failure to load or evaluate it raises (the caller decides what is transient and what fails the gate).
    An artefact that downloads but cannot be loaded (bad ``config.json``, missing, unreadable or
    mis-shaped weights) raises :class:`~pincode.core.errors.DataError` naming the version and the cause.
    """
    from pincode.core.errors import DataError
    from pincode.model.artifact import load_artifact

    folder = download(Path(out_dir) / f"champion-v{version}")
    try:
        model = load_artifact(folder)
    except Exception as exc:  # noqa: BLE001 - a torch size mismatch is a RuntimeError: name it as bad data
        raise DataError(f"champion v{version} cannot be loaded: {type(exc).__name__}: {exc}") from exc
    result = evaluate_models({"champion": model}, dataset_path, config, horizons_s, label="evaluate champion")
    path = result.save_json(Path(out_dir) / f"champion-v{version}.json")
    return {"version": version, "json": str(path), "dataset_id": result.dataset}


def register_challenger(
    tracker: Any,
    run_id: str,
    model_dir: str | Path,
    evaluation: Mapping[str, Any],
    champion: Mapping[str, Any] | None,
    dataset_id: str,
) -> str:
    """Log the evaluation (JSON, tables, figures) and the model to MLflow run ``run_id`` and register a
    version (alias ``challenger``) tagged with :func:`pincode.report.evaluation_report.version_tags`, the git commit,
    the dataset and the run; the version's number.

    ``tracker``: a :class:`pincode.registry.tracking.Tracker`; ``evaluation``: :func:`evaluate_challenger`'s result.
    """
    from pincode.forecast.pyfunc import log_forecaster
    from pincode.registry.tracking import git_commit
    from pincode.report.evaluation_report import version_tags

    report = json.loads(Path(evaluation["json"]).read_text(encoding="utf-8"))
    files = [p for p in Path(evaluation["report_dir"]).iterdir() if p.is_file() and p.name != "evaluation.json"]
    tracker.log_evaluation(run_id, report, files)
    uri = log_forecaster(tracker, run_id, model_dir)
    tags = version_tags(report, dict(champion) if champion is not None else None)
    tags.update({"git_commit": git_commit(), "dataset_id": dataset_id, "run_id": run_id})
    return tracker.register(uri, run_id, tags)


def gate_challenger(
    tracker: Any, version: str, evaluation: Mapping[str, Any], champion: Mapping[str, Any] | None, config: Any
) -> dict[str, Any]:
    """Gate version ``version`` (:func:`pincode.registry.gates.judge`, fail closed), tag the version and its run with
    the verdict and the thresholds, and move ``champion`` to it on ``promote`` (the old one becomes
    ``previous-champion``).

    ``config``: the ``[gates]`` :class:`pincode.registry.gates.GateConfig`. Returns the verdict, reason, version,
    the champion now, the previous champion (on promote) and the three ADEs compared.
    """
    from pincode.registry.gates import judge

    report = json.loads(Path(evaluation["json"]).read_text(encoding="utf-8"))
    evidence, decision, tags = judge(report, config, champion)
    tracker.tag_version(version, tags)
    previous = tracker.promote(version, decision.reason, by="gate") if decision.promote else None
    champion_now = tracker.aliases().get("champion")
    run_id = tracker.version(version).run_id
    if run_id:
        tracker.set_run_tags(run_id, tags)
    return {
        "verdict": decision.verdict,
        "reason": decision.reason,
        "version": version,
        "champion": champion_now,
        "previous_champion": previous,
        "challenger_ade_m": evidence.challenger_ade_m,
        "unicycle_ade_m": evidence.unicycle_ade_m,
        "champion_ade_m": evidence.champion_ade_m,
    }
