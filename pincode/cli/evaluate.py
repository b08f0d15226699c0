"""``pincode evaluate``: a model (or a tree of models) against the baselines; JSON (docs/evaluation.md) and a report."""

from __future__ import annotations

import dataclasses
import json
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import click

from pincode.core.errors import PincodeError
from pincode.core.progress import Progress

if TYPE_CHECKING:
    from pincode.settings import Settings


def _horizons(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(h) for h in text.split(",") if h.strip())
    except ValueError as exc:
        raise PincodeError(f"--horizons: expected comma-separated whole seconds, got {text!r}") from exc


@click.command("evaluate")
@click.option(
    "--model",
    "model",
    default=None,
    help="An artifact folder, a folder above artifacts (training output), "
    "or models:/NAME/VERSION | models:/NAME@ALIAS.",
)
@click.option(
    "--dataset",
    "dataset",
    type=click.Path(file_okay=False, exists=True, path_type=Path),
    required=True,
    help="Dataset folder (from `pincode dataset build`).",
)
@click.option(
    "--baselines",
    "baselines",
    default=None,
    help="all, none, or a comma list of unicycle (uni), calibrated_unicycle (cal), calibrated_unicycle_per_robot "
    "(cal_robot), constant_velocity (cv), stationary (stay), gru, lstm, tcn, transformer, and the simulator-only "
    "diagnostic "
    "unicycle_true_controls (true; needs the profile that simulated the lake), e.g. all,true "
    "(profile default: all).",
)
@click.option(
    "--baselines-dir",
    "baselines_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Folder of trained learned baselines (OUT/<name>/model); with --train-missing they are trained there.",
)
@click.option(
    "--train-missing",
    is_flag=True,
    help="Train requested learned baselines missing from --model/--baselines-dir (same loss and schedule as PINCoDE).",
)
@click.option(
    "--horizons",
    "horizons",
    default=None,
    help="Comma-separated horizons [s] (default: the profile's, curriculum ones when the windows are long enough).",
)
@click.option(
    "--split",
    default=None,
    help="Split to evaluate: test (the profiles' default: days no choice was made on), val, train.",
)
@click.option("--max-windows", type=int, default=None, help="Evaluate only the first N windows (default: all).")
@click.option("--stride", type=int, default=None, help="Evaluate every K-th window (windows overlap; default 1: all).")
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the evaluation JSON here ('-' for stdout).",
)
@click.option(
    "--report",
    "report_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Write the report (Markdown tables, PNG figures) into this folder.",
)
@click.option(
    "--train-ablations",
    is_flag=True,
    help="Train the ablations (pincode_no_physics, pincode_no_prior, node_no_controls, node_no_controls_no_physics, "
    "pincode_no_history, pincode_no_calibration, pincode_no_heading: those that change the run's model) into "
    "MODEL/ablations "
    "with the run's data, budget and schedule, when missing; --model must be a training run folder.",
)
@click.option(
    "--train-workers",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Trainings of --train-missing and --train-ablations run this many at a time, one process each, sharing "
    "the cores (0: one per usable core: two at a time, one thread each, on 2 cores; 1: one after the other at the "
    "profile's [train] threads).",
)
@click.option(
    "--tables",
    "tables_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the paper's tables (I, II, curriculum, III, moving/standing) with intervals into this "
    "Markdown file (docs/results.md), replacing this profile's section only.",
)
@click.option(
    "--fleet-dataset",
    "fleet_dataset",
    type=click.Path(file_okay=False, exists=True, path_type=Path),
    default=None,
    help="Also evaluate the PINCoDE models on this fleet dataset (--top-n 100): paper Table III.",
)
@click.option(
    "--finetuned",
    "finetuned",
    multiple=True,
    type=click.Path(file_okay=False, exists=True, path_type=Path),
    help="Fine-tuned model(s) for the fleet table (`pincode train finetune` output or artifact); repeatable.",
)
@click.option(
    "--plans",
    "plans_dir",
    type=click.Path(file_okay=False, exists=True, path_type=Path),
    default=None,
    help="Simulator plans folder (OUT/plans) of the fleet dataset: forecasts from planned vs logged controls.",
)
@click.option("--fleet-stride", type=int, default=None, help="Every K-th fleet window (default: --stride).")
@click.option(
    "--controls",
    type=click.Choice(["known", "logged"]),
    default=None,
    help="Inputs of every model: known (a live forecast: the causal start and history, the references of the plans "
    "known at each window's start) or logged (the paper's protocol: the logged future odometry, hindsight only). "
    "Default: the profile's [evaluate] controls.",
)
@click.option("--profile", default="demo", show_default=True, help="Profile name (demo, bench, paper) or a .toml path.")
@click.option("--quiet", is_flag=True, help="No progress lines.")
def command(
    model: str | None,
    dataset: Path,
    baselines: str | None,
    baselines_dir: Path | None,
    train_missing: bool,
    horizons: str | None,
    split: str | None,
    max_windows: int | None,
    stride: int | None,
    json_path: Path | None,
    report_dir: Path | None,
    train_ablations: bool,
    train_workers: int,
    tables_path: Path | None,
    fleet_dataset: Path | None,
    finetuned: tuple[Path, ...],
    plans_dir: Path | None,
    fleet_stride: int | None,
    controls: str | None,
    profile: str,
    quiet: bool,
) -> None:
    """Evaluate models and baselines on the same windows, horizons and controls of DATASET.

    With --fleet-dataset the PINCoDE models (joint in spatial groups, per_robot on all robots at once),
    the --finetuned ones and the unicycle are also scored on the fleet's windows (paper Table III), and
    with --plans from the simulator's plans as well.
    """
    from pincode.baselines.registry import ANALYTIC, DIAGNOSTIC, LEARNED, analytic_baseline, parse_baselines
    from pincode.data.loader import open_dataset
    from pincode.eval.evaluate import check_horizons, dataset_window_s, evaluate
    from pincode.eval.models import load_models, resolve_uri
    from pincode.report.evaluation_report import write_report
    from pincode.settings import Settings, overridden

    settings = Settings.load(profile)
    config = overridden(settings.evaluate, split=split, max_windows=max_windows, stride=stride, controls=controls)
    if config.threads:
        import torch

        torch.set_num_threads(config.threads)
    layout = settings.stage.model.layout
    wanted = parse_baselines(baselines if baselines is not None else config.baselines)
    explicit = baselines is not None and "all" not in [b.strip() for b in baselines.split(",")]
    if model is None and not wanted:
        raise PincodeError("nothing to evaluate: give --model and/or --baselines")

    ds = open_dataset(dataset)
    if config.controls == "known" and not ds.has_plans:
        raise PincodeError(
            f"--controls known: dataset {ds.id} has no plans (its lake had no plans table when it was built); "
            "ingest the source's plans (`pincode ingest --plans DIR`) and rebuild it, or use --controls logged"
        )
    if config.split not in ds.splits:
        raise PincodeError(
            f"dataset {ds.id} has no {config.split!r} split (it has {', '.join(ds.splits)}); rebuild it "
            f"with [dataset] test_fraction > 0 (or test_start/test_end), or pass --split val"
        )
    window_s = dataset_window_s(ds)
    train_config = settings.stage.train
    if horizons is not None:
        hs = check_horizons(_horizons(horizons), window_s)
    else:
        hs = check_horizons(config.horizons_s, window_s) + tuple(
            h for h in config.curriculum_horizons_s if h <= window_s
        )

    models: dict = {}
    aliases: dict[str, str] = {}
    info: dict = {}
    with tempfile.TemporaryDirectory(prefix="pincode-eval-") as tmp:
        if model is not None:
            path = resolve_uri(model, Path(tmp), settings.tracking) if model.startswith("models:/") else Path(model)
            if train_ablations:
                _train_ablations(path, dataset, settings, config.controls, quiet, train_workers)
            # the run's stage trained for the inputs fed here (known_<H>, not the cde_<H> it started from)
            selection = dataclasses.replace(train_config, inputs=config.controls)
            models, aliases, info = load_models(
                path, layout, config.device, train_config=selection, inputs=config.controls
            )
            for name in [n for n in models if n in LEARNED and n not in wanted]:
                del models[name], info[name]  # learned baselines not asked for
        if baselines_dir is not None and baselines_dir.exists():
            found, _, found_info = load_models(baselines_dir, None, config.device)
            for name, m in found.items():
                if name in LEARNED and name in wanted and name not in models:
                    _check_trained_inputs(baselines_dir, name, config.controls)
                    models[name], info[name] = m, found_info[name]
        for name in wanted:
            if name in ANALYTIC or name in DIAGNOSTIC:
                models[name] = analytic_baseline(name, dataset=ds, sim_config=settings.simulate)
        missing = [n for n in wanted if n in LEARNED and n not in models]
        if missing and train_missing:
            if baselines_dir is None:
                raise PincodeError("--train-missing needs --baselines-dir (where the trained baselines go)")
            from pincode.train.baselines import train_baselines

            # trained for the inputs they are judged on: --controls known trains on known-at-t0 inputs
            training = settings.baseline_training(inputs=config.controls)
            for name, summary in zip(
                missing, train_baselines(missing, dataset, training, baselines_dir, train_workers, progress=not quiet)
            ):
                click.echo(
                    f"trained {name}: {summary['params']} parameters (target {summary['target_params']}), "
                    f"{summary['steps']} steps, {summary['seconds']:.0f} s",
                    err=True,
                )
            found, _, found_info = load_models(baselines_dir, None, config.device)
            for name in missing:
                models[name], info[name] = found[name], found_info[name]
        elif missing:
            if explicit:
                raise PincodeError(
                    f"no trained {', '.join(missing)} under --model or --baselines-dir "
                    "(train them with --train-missing)"
                )
            click.echo(
                f"warning: skipping untrained learned baselines {', '.join(missing)} "
                "(give --baselines-dir, or --train-missing to train them)",
                err=True,
            )
        n_eval = -(-ds.n_windows(config.split) // config.stride)
        progress = Progress(
            "evaluate windows", total=min(n_eval, config.max_windows or 10**12), unit="windows", enabled=not quiet
        )
        result = evaluate(
            models, dataset, hs, split=config.split, config=config, aliases=aliases, info=info, progress=progress.update
        )
        fleet = None
        if fleet_dataset is not None:
            from pincode.forecast.fleet import run_fleet

            fleet = run_fleet(models, finetuned, fleet_dataset, config, plans_dir, fleet_stride, quiet)
    doc = result.to_json()
    if fleet is not None:
        doc["fleet"] = fleet.to_json()
    if json_path is not None and str(json_path) == "-":
        click.echo(json.dumps(doc, indent=2))
    elif json_path is not None:
        from pincode.core.atomic import write_text_atomic

        write_text_atomic(json_path, json.dumps(doc, indent=2) + "\n")
    if report_dir is not None:
        write_report(result, report_dir, config.histogram_horizon_s, fleet=fleet)
    if tables_path is not None:
        _write_tables(doc, tables_path, profile)
    if json_path is None or str(json_path) != "-":
        click.echo(summary_table(doc))
        if fleet is not None:
            from pincode.report.evaluation_report import fleet_table

            click.echo(fleet_table(fleet, result))


def _check_trained_inputs(baselines_dir: Path, name: str, controls: str) -> None:
    """Refuse a learned baseline trained on other inputs than the evaluation feeds (``[train] inputs`` in its
    artifact's ``trained`` record; a baseline from before that record is taken as trained on logged inputs)."""
    path = baselines_dir / name / "model" / "config.json"
    try:
        trained = json.loads(path.read_text(encoding="utf-8")).get("trained", {})
    except (OSError, ValueError):
        return  # the loader already read it; nothing more to say
    inputs = (trained.get("train") or {}).get("inputs", "logged")
    if inputs != controls:
        raise PincodeError(
            f"{path}: {name} was trained on {inputs} inputs, and this evaluation feeds {controls} ones "
            f"(--controls {controls}); give a --baselines-dir of baselines trained for them "
            "(--train-missing trains them there)"
        )


def _train_ablations(run: Path, dataset: Path, settings: Settings, controls: str, quiet: bool, workers: int) -> None:
    """Train the ablations missing under ``run/ablations`` (resume skips the finished ones) for the inputs the
    evaluation feeds (``controls``: known adds each ablation's ``known_<H>`` fine-tune), ``workers`` at a time."""
    from pincode.train.ablations import train_ablations

    if not (run / "ae" / "model").is_dir():
        raise PincodeError(
            f"--train-ablations: {run} is not a training run folder (no ae/model); "
            "give the folder `pincode train` wrote"
        )
    stage = dataclasses.replace(settings.stage, train=dataclasses.replace(settings.stage.train, inputs=controls))
    for name, result in train_ablations(dataset, stage, run, resume=True, progress=not quiet, workers=workers).items():
        click.echo(f"ablation {name}: {result.steps} steps, {result.seconds:.0f} s", err=True)


def _write_tables(doc: dict, path: Path, profile: str) -> None:
    """This profile's section of the results file, with the command line and the machine."""
    import shlex
    import sys

    from pincode.bench.machine import machine_info
    from pincode.report.results_doc import render_results, section_name, write_results

    command = "pincode " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    info = machine_info()
    machine = f"{info['cpu']}, {info['cores']} cores, torch {info['torch']}, {cpu_flags_note()}"
    name = Path(profile).stem
    section = section_name(name, doc)
    body = render_results(doc, profile=name, command=command, machine=machine)
    write_results(path, section, body, before=name if section != name else None)
    click.echo(f"tables: {path} (section {section})", err=True)


def cpu_flags_note() -> str:
    """Which of the precision-relevant CPU flags this machine has (avx2, avx512f, avx512_bf16, amx_bf16)."""
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return "CPU flags unknown"
    flags = set(next((ln.split(":", 1)[1].split() for ln in text.splitlines() if ln.startswith("flags")), []))
    have = [f for f in ("avx2", "avx512f", "avx512_bf16", "amx_bf16") if f in flags]
    return "flags " + (" ".join(have) if have else "none of avx2/avx512/amx")


def summary_table(doc: dict) -> str:
    """A plain-text ADE table of an evaluation JSON (one line per model; ``± half-width`` of the 95 % interval)."""
    hs = [str(h) for h in doc["horizons_s"]]
    unc = doc.get("uncertainty")
    lines = [
        f"dataset {doc['dataset']} split {doc['split']} ({', '.join(doc.get('split_days', [])) or 'days n/a'}): "
        f"{doc['windows']} windows x {doc['robots']} robots; controls {doc.get('controls', 'logged')}"
        + (
            f" (a known plan covers {100 * doc['plan_coverage']:.0f} % of the horizon on average)"
            if doc.get("plan_coverage") is not None
            else " (the logged future odometry: hindsight, the paper's protocol)"
        ),
        f"{'model':<32}" + "".join(f"{'ADE@' + h + 's':>16}" for h in hs) + f"{'params':>10}",
    ]
    for name, m in doc["models"].items():
        params = "-" if m.get("params") is None else str(m["params"])
        cells = []
        for h in hs:
            if h not in m["ade_m"]:
                cells.append(f"{'-':>16}")
            elif h in m.get("ade_ci_m", {}):
                lo, hi = m["ade_ci_m"][h]
                cells.append(f"{m['ade_m'][h]:>9.3f} ±{(hi - lo) / 2:.3f}")
            else:
                cells.append(f"{m['ade_m'][h]:>16.3f}")
        lines.append(f"{name:<32}" + "".join(cells) + f"{params:>10}")
    if unc:
        lines.append(
            f"± : half-width of the {unc['level']:.0%} interval, {unc['method']} over {unc['n_blocks']} "
            f"{unc['blocks']} blocks ({unc['draws']} draws)"
        )
    return "\n".join(lines)
