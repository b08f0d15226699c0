"""``pincode train all|ae|cde|known|curriculum|finetune``: the training stages from the command line.

Runs under ``torchrun`` unchanged (``torchrun --nproc_per_node 2 -m pincode train cde ...``): each
process trains on its shard of every batch and rank 0 writes checkpoints, artifacts and output.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import click

from pincode.train.stage_config import StageConfig

STAGES = {"ae": "train_autoencoder", "cde": "train_cde", "known": "train_known", "curriculum": "train_curriculum"}


@click.group("train")
def command() -> None:
    """Train the autoencoder, the latent CDE (60 s) and the curriculum stages (120/180/240 s)."""


def _options(func):
    options = [
        click.option(
            "--dataset",
            "dataset",
            type=click.Path(file_okay=False, exists=True, path_type=Path),
            required=True,
            help="Dataset folder (from `pincode dataset build`).",
        ),
        click.option(
            "--out",
            "out",
            type=click.Path(file_okay=False, path_type=Path),
            required=True,
            help="Training folder: OUT/ae, OUT/cde_60, OUT/curriculum_*, OUT/model.",
        ),
        click.option(
            "--profile",
            default="demo",
            show_default=True,
            help="Profile name (demo, bench, paper), a .toml path, or a resolved .json (Settings.to_plain: what a "
            "pinned retrain hands a stage it launches).",
        ),
        click.option("--resume", is_flag=True, help="Continue from the stage's checkpoint (skip finished stages)."),
        click.option(
            "--precision",
            type=click.Choice(["fp32", "bf16"]),
            default=None,
            help="Arithmetic of the forward pass (profile default: fp32).",
        ),
        click.option(
            "--layout", type=click.Choice(["joint", "per_robot"]), default=None, help="Model layout (profile default)."
        ),
        click.option(
            "--inputs",
            type=click.Choice(["logged", "known"]),
            default=None,
            help="What the CDE and curriculum stages train on: known (the causal start and the references of the "
            "plans known at each window's start: a live forecast's inputs) or logged (the logged future odometry, "
            "the paper's protocol). Profile default: [train] inputs.",
        ),
        click.option(
            "--max-steps",
            type=int,
            default=None,
            help="Cap the stage's steps (profile [train.autoencoder], [train.cde] or [train.curriculum] max_steps).",
        ),
        click.option(
            "--json",
            "json_path",
            type=click.Path(dir_okay=False, path_type=Path),
            default=None,
            help="Write the stage result as JSON to this file ('-' for stdout).",
        ),
        click.option("--quiet", is_flag=True, help="No progress line."),
        click.option(
            "--tracking-run",
            default=None,
            metavar="RUN_ID",
            help="Log the stage's per-step metrics into this MLflow run (profile [tracking]; rank 0 only).",
        ),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def _run(
    stage: str,
    dataset: Path,
    out: Path,
    profile: str,
    resume: bool,
    precision: str | None,
    layout: str | None,
    inputs: str | None,
    max_steps: int | None,
    json_path: Path | None,
    quiet: bool,
    tracking_run: str | None,
) -> None:
    from pincode.train import stages

    names = list(STAGES) if stage == "all" else [stage]
    main = int(os.environ.get("RANK", "0")) == 0
    logger = _tracking_logger(profile, tracking_run) if (tracking_run and main) else None
    documents = []
    for name in names:
        schedule = {"ae": "autoencoder", "cde": "cde", "known": "known", "curriculum": "curriculum"}[name]
        config = stage_config(profile, layout=layout, precision=precision, inputs=inputs, **{schedule: max_steps})
        if name == "known" and stage == "all" and stages.known_stage_name(config) is None:
            continue  # trained for logged inputs: no known-input fine-tune
        result = getattr(stages, STAGES[name])(dataset, config, out, logger=logger, resume=resume, progress=not quiet)
        if not main:
            continue
        if stage == "all":
            documents.append(result.to_dict())
            if json_path is None or str(json_path) != "-":
                _report(result, None)
        else:
            _report(result, json_path)
        if name == "curriculum" and (json_path is None or str(json_path) != "-"):
            _report_selection(result, out, config.train)
    if main and stage == "all" and json_path is not None:
        document = json.dumps({"stages": documents}, indent=1, sort_keys=True)
        if str(json_path) == "-":
            click.echo(document)
        else:
            json_path.write_text(document + "\n", encoding="utf-8")


def stage_config(
    profile: str,
    layout: str | None = None,
    precision: str | None = None,
    inputs: str | None = None,
    **max_steps: int | None,
) -> StageConfig:
    """The profile's ``[model]`` and ``[train]`` with the options given (None: the profile's value):
    ``layout`` of the model, ``precision`` and ``inputs`` of the training, and ``max_steps`` of the
    schedules named (``cde=5``: ``[train.cde] max_steps = 5``)."""
    from pincode.settings import Settings, overridden

    stage = Settings.load(profile).stage
    train = stage.train
    schedules = {name: overridden(getattr(train, name), max_steps=steps) for name, steps in max_steps.items()}
    return StageConfig(
        overridden(stage.model, layout=layout), overridden(train, precision=precision, inputs=inputs, **schedules)
    )


def _tracking_logger(profile: str, run_id: str):
    """The per-step metrics logger of MLflow run ``run_id`` on the profile's tracking server."""
    from pincode.settings import Settings

    return Settings.load(profile).tracker().logger(run_id)


def _report_selection(result, out: Path, train_config) -> None:
    """Which stage the profile's rule makes the run's model (what the monthly flow registers)."""
    from pincode.train.selection import select_stage

    first = f"known_{train_config.horizon_s}" if train_config.inputs == "known" else f"cde_{train_config.horizon_s}"
    cde_metrics = out / first / "metrics.json"  # the stage the curriculum started from, on the same inputs
    stages = [json.loads(cde_metrics.read_text(encoding="utf-8"))] if cde_metrics.is_file() else []
    stages += [s.to_dict() for s in result.stages]
    chosen = select_stage(stages, train_config.selection_horizon_s, train_config.select_stage)
    click.echo(f"model of this run: {chosen.reason}; artifact {chosen.artifact}")


def _report(result, json_path: Path | None) -> None:
    document = json.dumps(result.to_dict(), indent=1, sort_keys=True)
    if json_path is not None and str(json_path) == "-":
        click.echo(document)
        return
    metrics = " ".join(f"{k}={v:.4g}" for k, v in sorted(result.metrics.items()))
    click.echo(
        f"{result.stage}: {result.steps} steps, {result.windows_per_s:.1f} windows/s, {result.seconds:.0f} s; "
        f"{metrics}; model {result.artifact}"
    )
    if json_path is not None:
        json_path.write_text(document + "\n", encoding="utf-8")


@command.command("all")
@_options
def all_stages(**kwargs) -> None:
    """Every stage of the profile in the monthly retrain's order: the autoencoder, the CDE (60 s), the known-input
    fine-tune (with [train] inputs = known), the curriculum.

    --max-steps caps each stage; --resume skips the stages already finished.
    """
    _run("all", **kwargs)


@command.command("ae")
@_options
def ae(**kwargs) -> None:
    """Pretrain the pose autoencoder until its reconstruction error is below the target."""
    _run("ae", **kwargs)


@command.command("cde")
@_options
def cde(**kwargs) -> None:
    """Train the latent CDE at 60 s on the frozen autoencoder (needs `pincode train ae`)."""
    _run("cde", **kwargs)


@command.command("known")
@_options
def known(**kwargs) -> None:
    """Fine-tune the CDE stage on known-at-t0 inputs ([train] inputs = known; needs `pincode train cde`)."""
    _run("known", **kwargs)


@command.command("curriculum")
@_options
def curriculum(**kwargs) -> None:
    """Fine-tune the CDE at 120, 180 and 240 s, each stage from the previous one."""
    _run("curriculum", **kwargs)


@command.command("finetune")
@click.option(
    "--dataset",
    "dataset",
    type=click.Path(file_okay=False, exists=True, path_type=Path),
    required=True,
    help="Fleet dataset folder (built with --top-n R, e.g. 100).",
)
@click.option(
    "--init",
    "init",
    type=click.Path(file_okay=False, exists=True, path_type=Path),
    required=True,
    help="The N-robot model artifact to start from (e.g. RUN/cde_60/model).",
)
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Output folder: OUT/finetune_<H>/{checkpoint.pt, metrics.json, model/}.",
)
@click.option("--profile", default="demo", show_default=True, help="Profile name (demo, bench, paper) or a .toml path.")
@click.option("--horizon", "horizon", type=int, default=None, help="Training horizon [s] (profile [train] horizon_s).")
@click.option("--max-steps", type=int, default=None, help="Cap the stage's steps (profile [train.cde] max_steps).")
@click.option("--precision", type=click.Choice(["fp32", "bf16"]), default=None, help="Forward-pass arithmetic.")
@click.option("--resume", is_flag=True, help="Continue from the stage's checkpoint.")
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the stage result as JSON to this file ('-' for stdout).",
)
@click.option("--quiet", is_flag=True, help="No progress line.")
def finetune(
    dataset: Path,
    init: Path,
    out: Path,
    profile: str,
    horizon: int | None,
    max_steps: int | None,
    precision: str | None,
    resume: bool,
    json_path: Path | None,
    quiet: bool,
) -> None:
    """Fine-tune an N-robot model on N-robot spatial chunks (groups at t = 0) of a fleet dataset's windows."""
    from pincode.train.finetune import finetune_fleet

    config = stage_config(profile, precision=precision, cde=max_steps)
    result = finetune_fleet(dataset, init, config, out, horizon_s=horizon, resume=resume, progress=not quiet)
    if int(os.environ.get("RANK", "0")) != 0:
        return
    _report(result, json_path)
