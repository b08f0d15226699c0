"""Flow ``evaluate-and-register``: evaluate, log to MLflow, register, gate, report.

Each task calls one function of ``pincode.retrain.evaluate_register`` (the report's text:
``pincode.report.evaluation_report``).

1. ``evaluate-challenger``: the new model and the analytic baselines (unicycle, constant
   velocity) on the dataset's validation windows (``pincode.eval.evaluate``), report folder
   written by ``pincode.report.evaluation_report.write_report``; cached on (dataset, model, config, code).
2. ``evaluate-champion``: the current ``champion`` (if any) downloaded from the registry and
   re-evaluated on the *same* windows. Never cached: the champion moves.
3. ``register-challenger``: log the evaluation JSON, report and model to the run; register a
   version of ``pincode-forecaster`` (alias ``challenger``) tagged with the ADEs and provenance.
4. ``gate``: ``pincode.registry.gates.judge`` (fail closed); tags the verdict and reason; moves
   ``champion`` only on ``promote`` (the old one becomes ``previous-champion``).
5. a Markdown artifact ``retrain-report`` with the ADE table, the verdict and the month's "Data health"
   table (when the retrain passes its ``data-health`` document), linked to the run.
6. on ``reject``: ``gate-reject-alert`` (``flows.alerts``), a line in the profile's alerts file and a
   ``retrain-alert`` artifact.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE

from flows.alerts import gate_reject_alert
from flows.caching import OutputChecked, retry_transient
from flows.pinned import Profile, pin, settings_of
from flows.train_forecaster import artifact_digest

EVAL_CODE = (
    "pincode/eval",
    "pincode/baselines",
    "pincode/model",
    "pincode/data/loader.py",
    "pincode/data/calibration.py",
)


def _settings(profile: Profile):

    return settings_of(profile)


def horizons(profile: Profile) -> list[int]:
    """The retrain's horizons [s]: the evaluation's, the curriculum's and the gate's."""
    return _settings(profile).gate_horizons_s()


def _challenger_parts(p: dict[str, Any]) -> Any:
    settings = _settings(p["profile"])
    learned = {name: artifact_digest(folder) for name, folder in sorted((p.get("learned") or {}).items())}
    return (
        p["dataset_id"],
        artifact_digest(p["model_dir"]),
        str(Path(p["out_dir"]).resolve()),
        settings.evaluate,
        settings.gate_horizons_s(),
        learned,
    )


@task(
    name="evaluate-challenger",
    cache_policy=OutputChecked(parts=_challenger_parts, code=EVAL_CODE),
    persist_result=True,
    result_serializer="json",
    retries=1,
    retry_delay_seconds=[5],
    retry_condition_fn=retry_transient,
)
def evaluate_challenger(
    dataset_path: str,
    dataset_id: str,
    model_dir: str,
    out_dir: str,
    profile: Profile,
    learned: dict[str, str] | None = None,
) -> dict[str, Any]:
    """Evaluate the new model beside the analytic baselines and the ``learned`` ones (name -> artifact
    folder); writes ``out_dir`` (report + JSON). ``pincode.retrain.evaluate_register.evaluate_challenger``."""
    from pincode.retrain.evaluate_register import evaluate_challenger as run

    settings = _settings(profile)
    return run(dataset_path, model_dir, out_dir, settings.evaluate, settings.gate_horizons_s(), learned)


@task(
    name="evaluate-champion",
    cache_policy=NO_CACHE,
    retries=2,
    retry_delay_seconds=[2, 10],
    retry_condition_fn=retry_transient,
)
def evaluate_champion(dataset_path: str, out_dir: str, profile: Profile) -> dict[str, Any] | None:
    """Re-evaluate the registry's ``champion`` on the same windows; None before the first champion.

    A champion that cannot be loaded or evaluated (other layout, corrupt artifact) is reported with
    ``"error"`` and no numbers, so the gate fails closed; transient errors are raised (and retried).
    """
    from flows.caching import is_transient
    from pincode.retrain.evaluate_register import evaluate_champion as run

    settings = _settings(profile)
    tracker = settings.tracker()
    champ = tracker.champion()
    if champ is None:
        return None
    try:
        return run(
            lambda folder: tracker.download_forecaster(champ.version, folder),
            champ.version,
            dataset_path,
            out_dir,
            settings.evaluate,
            settings.gate_horizons_s(),
        )
    except Exception as exc:  # noqa: BLE001 - any failure to re-evaluate must fail the gate closed
        if is_transient(exc):
            raise
        get_run_logger().warning("champion v%s could not be re-evaluated: %s", champ.version, exc)
        return {
            "version": champ.version,
            "json": None,
            "dataset_id": None,
            "error": f"{type(exc).__name__}: {exc}"[:500],
        }


@task(
    name="register-challenger",
    cache_policy=NO_CACHE,
    retries=2,
    retry_delay_seconds=[2, 10],
    retry_condition_fn=retry_transient,
)
def register_challenger(
    run_id: str,
    model_dir: str,
    evaluation: dict[str, Any],
    champion: dict[str, Any] | None,
    dataset_id: str,
    profile: Profile,
) -> str:
    """Log evaluation and model to run ``run_id``, register a version (alias ``challenger``); its number."""
    from pincode.retrain.evaluate_register import register_challenger as run

    return run(_settings(profile).tracker(), run_id, model_dir, evaluation, champion, dataset_id)


@task(name="gate", cache_policy=NO_CACHE, retries=2, retry_delay_seconds=[2, 10], retry_condition_fn=retry_transient)
def gate(version: str, evaluation: dict[str, Any], champion: dict[str, Any] | None, profile: Profile) -> dict[str, Any]:
    """Decide with ``pincode.registry.gates.judge``; tag the version; promote on ``promote``. Fails closed."""
    from pincode.retrain.evaluate_register import gate_challenger

    settings = _settings(profile)
    return gate_challenger(settings.tracker(), version, evaluation, champion, settings.gates)


@task(name="run-url", cache_policy=NO_CACHE, retries=2, retry_delay_seconds=[2, 10], retry_condition_fn=retry_transient)
def run_url(run_id: str, profile: Profile) -> str | None:
    """The MLflow UI's page of run ``run_id`` (the tracking server names its experiment); None off a server."""
    return _settings(profile).tracker().run_url(run_id)


@task(
    name="log-report", cache_policy=NO_CACHE, retries=2, retry_delay_seconds=[2, 10], retry_condition_fn=retry_transient
)
def log_report(run_id: str, path: str, profile: Profile) -> None:
    """Log the retrain report at ``path`` to MLflow run ``run_id`` (artifact folder ``evaluation``)."""
    _settings(profile).tracker().log_artifact(run_id, path, "evaluation")


@task(name="retrain-report", cache_policy=NO_CACHE)
def publish_report(markdown: str, out_dir: str) -> str:
    """Create the ``retrain-report`` Markdown artifact and write it to ``out_dir/retrain_report.md``."""
    from prefect.artifacts import create_markdown_artifact

    from pincode.core.atomic import write_text_atomic

    path = Path(out_dir) / "retrain_report.md"
    write_text_atomic(path, markdown)
    create_markdown_artifact(key="retrain-report", markdown=markdown, description="ADE table and gate verdict")
    return str(path)


@flow(name="evaluate-and-register", log_prints=True)
def evaluate_and_register(
    run_id: str,
    dataset_path: str,
    dataset_id: str,
    model_dir: str,
    out_dir: str,
    profile: Profile = "demo",
    month: str | None = None,
    selection: str | None = None,
    learned: dict[str, str] | None = None,
    health: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Evaluate the new model, register it as ``challenger`` and gate it; returns the decision and report.

    ``selection`` (why this training stage is the model) goes into the report; ``learned``
    (baseline name -> artifact folder) are evaluated beside the analytic baselines; ``health`` (the
    ``data-health`` document of the month) becomes the report's "Data health" table.
    """
    profile = pin(profile)  # read once (a name) or as the parent resolved it: every task below gets it
    logger = get_run_logger()
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    evaluation = evaluate_challenger(
        dataset_path, dataset_id, model_dir, str(Path(out_dir) / "report"), profile, learned
    )
    champion = evaluate_champion(dataset_path, out_dir, profile)
    version = register_challenger(run_id, model_dir, evaluation, champion, dataset_id, profile)
    decision = gate(version, evaluation, champion, profile)
    from pincode.report.evaluation_report import markdown_report

    report = json.loads(Path(evaluation["json"]).read_text())
    markdown = markdown_report(month, report, champion, decision, run_url(run_id, profile), selection, health)
    path = publish_report(markdown, out_dir)
    log_report(run_id, path, profile)
    logger.info("gate: %s (%s); champion now %s", decision["verdict"], decision["reason"], decision["champion"])
    if decision["verdict"] != "promote":  # the alert never fails the run: the decision stands either way
        alerted = gate_reject_alert(decision, month, profile, run_id, path, return_state=True)
        if not alerted.is_completed():
            logger.warning("the gate-reject alert could not be written: %s", alerted.message)
    return {**decision, "report": path, "markdown": markdown, "run_id": run_id}
