"""Flow ``train-forecaster``: autoencoder -> CDE at 60 s -> each curriculum stage, one task each.

Each task calls one stage function of ``pincode.train.stages`` on the dataset folder and writes
into one training folder (``runs_root/<key>``, the key a hash of the dataset id, the stage config
and the model/training code), with ``resume=True`` so a crashed stage restarts from its last
checkpoint. A stage's cache key also holds the fingerprint of the model it starts from, so
retraining the autoencoder retrains everything after it, and nothing else. Per-step metrics go to
the MLflow run ``run_id`` under the stage's prefix (``ae/``, ``cde_60/``, ``curriculum_120/``); each
stage's progress line (step, losses, windows/s, ETA: ``pincode.core.progress``) goes to the run's logs.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE

from flows.caching import OutputChecked, digest, files_fingerprint, retry_transient
from flows.pinned import Profile, pin, profile_name, settings_of

TRAIN_CODE = ("pincode/model", "pincode/train", "pincode/data/loader.py", "pincode/baselines")


def stage_config(profile: Profile, curriculum: tuple[int, ...] | None = None):
    """The profile's ``StageConfig``; ``curriculum`` replaces ``train.curriculum_horizons_s``."""

    cfg = settings_of(profile).stage
    if curriculum is not None:
        cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, curriculum_horizons_s=tuple(curriculum)))
    return cfg


def artifact_digest(folder: str | Path | None) -> str:
    """Fingerprint of a model folder (its files' names, sizes and mtimes); ``"none"`` without one."""
    if folder is None:
        return "none"
    return files_fingerprint(p for p in Path(folder).rglob("*") if p.is_file())


def _logger(run_id: str | None, profile: Profile):
    if not run_id:
        return None

    return settings_of(profile).tracker().logger(run_id)


def _result(res: Any) -> dict[str, Any]:
    out = res.to_dict()
    out["outputs"] = [str(res.artifact)]
    return out


def launch_stage(
    launcher: str, stage: str, dataset_path: str, out_dir: str, profile: Profile, run_id: str | None
) -> dict[str, Any]:
    """``pincode.train.launch.launch_stage``: ``pincode train STAGE`` under ``launcher`` (``subprocess``,
    ``torchrun-N``), its final metrics into the MLflow run ``run_id``; its result.

    The child's lines go to the ``pincode.train.launched`` logger, which reaches the flow run's logs
    and ``flows.follow`` as the in-process stages' progress does. A resolved ``profile`` (a pinned run)
    reaches the child as a JSON file in ``out_dir`` (``pincode.settings.write_resolved``), so the child
    trains on the configuration the run started with, whatever the profile file says by then.
    """
    from pincode.settings import write_resolved
    from pincode.train.launch import launch_stage as launch

    name = profile_name(profile)
    if isinstance(profile, dict):
        name = str(write_resolved(settings_of(profile), Path(out_dir) / f".settings-{stage}.json"))
    return launch(launcher, stage, dataset_path, out_dir, name, run_id, logger=_logger(run_id, profile))


def _launched(launcher: str) -> bool:
    from pincode.train.launch import is_launched

    return is_launched(launcher)


def _parts(p: dict[str, Any]) -> Any:
    return (
        p["dataset_id"],
        str(Path(p["out_dir"]).resolve()),
        stage_config(p["profile"], p.get("curriculum")),
        p.get("init_digest", "none"),
    )


_TASK: dict[str, Any] = dict(  # the task options the three stage tasks share
    cache_policy=OutputChecked(parts=_parts, code=TRAIN_CODE),
    persist_result=True,
    result_serializer="json",
    retries=1,
    retry_delay_seconds=[5],
    retry_condition_fn=retry_transient,
)


def _run_stage(
    train_fn: Any, cli_stage: str, dataset_path: str, out_dir: str, profile: Profile, run_id: str | None, launcher: str
) -> dict[str, Any]:
    """One stage task's body: ``pincode train CLI_STAGE`` under ``launcher``, or ``train_fn`` in this process."""
    if _launched(launcher):
        return launch_stage(launcher, cli_stage, dataset_path, out_dir, profile, run_id)
    return _result(
        train_fn(
            dataset_path, stage_config(profile), out_dir, logger=_logger(run_id, profile), resume=True, progress=True
        )
    )


@task(name="train-autoencoder", **_TASK)
def train_autoencoder_task(
    dataset_path: str,
    dataset_id: str,
    out_dir: str,
    profile: Profile,
    run_id: str | None = None,
    init_digest: str = "none",
    launcher: str = "",
) -> dict[str, Any]:
    """``train_autoencoder`` into ``out_dir/ae``; the stage result (``metrics["recon_m"]``)."""
    from pincode.train.stages import train_autoencoder

    return _run_stage(train_autoencoder, "ae", dataset_path, out_dir, profile, run_id, launcher)


@task(name="train-cde", **_TASK)
def train_cde_task(
    dataset_path: str,
    dataset_id: str,
    out_dir: str,
    profile: Profile,
    run_id: str | None = None,
    init_digest: str = "none",
    launcher: str = "",
) -> dict[str, Any]:
    """``train_cde`` (60 s) on the frozen autoencoder of ``out_dir/ae``."""
    from pincode.train.stages import train_cde

    return _run_stage(train_cde, "cde", dataset_path, out_dir, profile, run_id, launcher)


@task(name="train-known", **_TASK)
def train_known_task(
    dataset_path: str,
    dataset_id: str,
    out_dir: str,
    profile: Profile,
    run_id: str | None = None,
    init_digest: str = "none",
    launcher: str = "",
) -> dict[str, Any]:
    """``train_known``: the CDE stage of ``out_dir`` fine-tuned on known-at-t0 inputs (``[train] inputs = "known"``)."""
    from pincode.train.stages import train_known

    return _run_stage(train_known, "known", dataset_path, out_dir, profile, run_id, launcher)


@task(name="train-curriculum-stage", **_TASK)
def train_curriculum_task(
    dataset_path: str,
    dataset_id: str,
    out_dir: str,
    profile: Profile,
    curriculum: list[int] | None,
    run_id: str | None = None,
    init_digest: str = "none",
    launcher: str = "",
) -> dict[str, Any]:
    """The last curriculum stage of ``curriculum`` (earlier ones are already done and reused).

    With a ``launcher``, ``curriculum`` must be None: the CLI trains every stage of the profile.
    """
    from pincode.train.stages import train_curriculum

    if _launched(launcher):
        return launch_stage(launcher, "curriculum", dataset_path, out_dir, profile, run_id)
    assert curriculum is not None  # None only with a launcher (returned above)
    cfg = stage_config(profile, tuple(curriculum))
    return _result(
        train_curriculum(dataset_path, cfg, out_dir, logger=_logger(run_id, profile), resume=True, progress=True)
    )


def _baseline_parts(p: dict[str, Any]) -> Any:

    return (
        p["name"],
        p["dataset_id"],
        str(Path(p["out_dir"]).resolve()),
        settings_of(p["profile"]).baseline_training(),
    )


@task(
    name="train-baseline",
    cache_policy=OutputChecked(parts=_baseline_parts, code=TRAIN_CODE),
    persist_result=True,
    result_serializer="json",
    retries=1,
    retry_delay_seconds=[5],
    retry_condition_fn=retry_transient,
)
def train_baseline_task(
    name: str, dataset_path: str, dataset_id: str, out_dir: str, profile: Profile
) -> dict[str, Any]:
    """Train learned baseline ``name`` (GRU, LSTM, TCN, transformer) into ``out_dir/baselines/<name>``,
    with PINCoDE's loss, schedule and parameter budget (``pincode.train.baselines``); its summary."""
    from pincode.train.baselines import train_baseline

    summary = train_baseline(
        name,
        dataset_path,
        settings_of(profile).baseline_training(),
        Path(out_dir) / "baselines",
        resume=True,
        progress=True,
    )
    summary["outputs"] = [str(summary["artifact"])]
    return summary


def training_folder(runs_root: str, dataset_id: str, profile: Profile) -> str:
    """``runs_root/<hash of dataset id, stage config, training code>``: one folder per distinct training."""
    from flows.caching import code_version

    return str(Path(runs_root) / digest(dataset_id, stage_config(profile), code_version(*TRAIN_CODE))[:16])


@flow(name="train-forecaster", log_prints=True)
def train_forecaster(
    dataset_path: str,
    dataset_id: str,
    runs_root: str = "data/runs",
    profile: Profile = "demo",
    run_id: str | None = None,
    launcher: str = "",
    learned_baselines: list[str] | None = None,
) -> dict[str, Any]:
    """Train every stage in order; returns ``{"model_dir", "selected_stage", "folder", "stages",
    "baselines": {name: artifact}}``.

    ``learned_baselines`` (names among gru, lstm, tcn, transformer) are trained after the stages,
    one task each, into ``folder/baselines/<name>`` (cached like the stages).

    ``launcher`` is a name (``pincode.train.launch``): ``local`` (or empty) runs each stage in the task's
    process; ``subprocess`` or ``torchrun-N`` (DDP on N processes, docs/training.md) runs each as
    ``python [-m torch.distributed.run ...] -m pincode train STAGE ...``, and the curriculum is one task.
    An unknown name fails before any work.
    """
    from pincode.train.launch import check_launcher

    launcher = check_launcher(launcher)
    profile = pin(profile)  # read once (a name) or as the parent resolved it: every task below gets it
    logger = get_run_logger()
    out_dir = training_folder(runs_root, dataset_id, profile)
    stage_limit = _stage_limit(profile)
    common: dict[str, Any] = dict(
        dataset_path=dataset_path,
        dataset_id=dataset_id,
        out_dir=out_dir,
        profile=profile,
        run_id=run_id,
        launcher=launcher,
    )
    stages = [train_autoencoder_task.with_options(timeout_seconds=stage_limit)(**common)]
    logger.info("autoencoder: %s", stages[-1]["metrics"])
    cde_task = train_cde_task.with_options(timeout_seconds=stage_limit)
    stages.append(cde_task(**common, init_digest=artifact_digest(stages[-1]["artifact"])))
    logger.info("%s: %s", stages[-1]["stage"], stages[-1]["metrics"])
    config = stage_config(profile)
    if config.train.inputs == "known":  # fine-tune the CDE stage on known-at-t0 inputs; choose among those
        known_task = train_known_task.with_options(timeout_seconds=stage_limit)
        stages.append(known_task(**common, init_digest=artifact_digest(stages[-1]["artifact"])))
        logger.info("%s: %s", stages[-1]["stage"], stages[-1]["metrics"])
    horizons = list(config.train.curriculum_horizons_s)
    if _launched(launcher):
        curriculum_task = train_curriculum_task.with_options(timeout_seconds=stage_limit)
        last = curriculum_task(**common, curriculum=None, init_digest=artifact_digest(stages[-1]["artifact"]))
        stages.extend(last.get("stages") or [last])
        logger.info("%s: %s", stages[-1]["stage"], stages[-1]["metrics"])
    else:
        for i in range(len(horizons)):
            stage_task = train_curriculum_task.with_options(
                task_run_name=f"train-curriculum-{horizons[i]}", timeout_seconds=stage_limit
            )
            stages.append(
                stage_task(**common, curriculum=horizons[: i + 1], init_digest=artifact_digest(stages[-1]["artifact"]))
            )
            logger.info("%s: %s", stages[-1]["stage"], stages[-1]["metrics"])
    # with known inputs the CDE stage validated on the logged odometry: not comparable, not a candidate
    logged_cde = f"cde_{config.train.horizon_s}" if config.train.inputs == "known" else None
    chosen = choose_model([s for s in stages if s["stage"] != logged_cde], profile, run_id)
    logger.info("model of this run: %s", chosen["reason"])
    baselines = {}
    for name in learned_baselines or []:
        summary = train_baseline_task.with_options(task_run_name=f"train-baseline-{name}", timeout_seconds=stage_limit)(
            name, dataset_path, dataset_id, out_dir, profile
        )
        logger.info("baseline %s: %s parameters, %s", name, summary["params"], summary["metrics"])
        baselines[name] = str(summary["artifact"])
    return {
        "model_dir": chosen["artifact"],
        "selected_stage": chosen["stage"],
        "selection": chosen,
        "folder": out_dir,
        "stages": stages,
        "baselines": baselines,
    }


def _stage_limit(profile: Profile) -> float:
    """``[timeouts] train_stage_s`` of the profile: each training task's ``timeout_seconds``."""

    return settings_of(profile).timeouts.train_stage_s


@task(
    name="choose-model",
    cache_policy=NO_CACHE,
    retries=2,
    retry_delay_seconds=[2, 10],
    retry_condition_fn=retry_transient,
)
def choose_model(stages: list[dict[str, Any]], profile: Profile, run_id: str | None) -> dict[str, Any]:
    """``pincode.train.selection.select_stage`` by the profile's rule; tagged on the MLflow run."""
    from pincode.train.selection import select_stage

    tc = stage_config(profile).train
    chosen = dataclasses.asdict(select_stage(stages, tc.selection_horizon_s, tc.select_stage))
    mlflow_logger = _logger(run_id, profile)
    if mlflow_logger is not None:
        mlflow_logger.set_tags({"selected_stage": chosen["stage"], "selected_stage.reason": chosen["reason"][:5000]})
    return chosen
