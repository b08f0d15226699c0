"""``pincode bench inference | pipeline | training | all [--json FILE]``: figures for this machine;
``pincode bench forecast --model DIR ...``: a floor's forecast latency and throughput;
``pincode bench report``: docs/benchmarks.md regenerated from the history of runs.

Every run of a figures kind and of ``forecast`` appends a record to the JSON history
(:mod:`pincode.bench.history`; ``--history FILE|none``), ``--isa avx2`` runs the command again with
torch's kernels held to AVX2 (:data:`pincode.bench.machine.AVX2_EMULATION`).

Each figures kind prints a table and, with ``--json``, writes the benchmark JSON (docs/benchmarks.md) with the machine
beside the figures; while it runs, a progress line per timed run (step, repeat, ETA) goes to stderr.
``--quick`` shrinks every case to seconds (for the test suite and a first look), never for reporting.
``forecast`` (:mod:`pincode.bench.forecast`) prints a line per model and, with ``--json``, its own JSON.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import click

from pincode.cli.json_out import emit, json_option, to_stdout
from pincode.core.errors import PincodeError
from pincode.settings import Settings

KINDS = ("inference", "pipeline", "training", "all")


@click.group(name="bench")
def command() -> None:
    """Benchmark this machine (docs/benchmarks.md): inference, pipeline, training, all (figures), forecast (latency)."""


_HISTORY_OPTION = click.option(
    "--history",
    "history",
    default=None,
    metavar="FILE|none",
    help="Append this run's record to FILE, the JSON history docs/benchmarks.md is generated from (default "
    "$PINCODE_BENCH_HISTORY, else docs/benchmarks/history.jsonl of the source tree; none: not recorded). "
    "--quick runs are recorded only when FILE is given.",
)

_FIGURE_OPTIONS = [
    json_option("the figures"),
    click.option(
        "--quick",
        is_flag=True,
        help="Tiny cases that run in seconds (checks that the bench works; not figures to report).",
    ),
    click.option(
        "--batch",
        type=int,
        default=None,
        help="inference: sequences per forward pass (default 2048); "
        "training: windows per step (default: the profile's [train.cde] batch_size).",
    ),
    click.option("--horizon", "horizon_s", type=int, default=None, help="inference: seconds forecast (default 60)."),
    click.option(
        "--model",
        "model_dir",
        type=click.Path(exists=True, file_okay=False, path_type=Path),
        default=None,
        help="inference: a trained model folder (e.g. the demo's champion) for the bf16 ADE change; "
        "a per_robot one is also the champion timed.",
    ),
    click.option(
        "--train-seconds",
        type=float,
        default=None,
        help="inference: without --model, seconds to train a model here for the bf16 ADE change "
        "(default 20; 0: none). Only where the CPU has native bf16.",
    ),
    click.option("--repeats", type=int, default=None, help="Timed repeats after one warm-up (default 3)."),
    click.option("--threads", type=int, default=None, help="torch intra-op threads (default: torch's choice)."),
    click.option(
        "--workdir",
        type=click.Path(file_okay=False, path_type=Path),
        default=None,
        help="pipeline: where the simulated lakes are written (default a temporary folder).",
    ),
    click.option("--days", "days_list", default=None, help="pipeline: comma-separated day counts (default 1,3,7)."),
    click.option(
        "--robots", "robots_list", default=None, help="pipeline: comma-separated fleet sizes (default 10,100)."
    ),
    click.option(
        "--source",
        type=click.Choice(["simulate", "synthetic"]),
        default="simulate",
        show_default=True,
        help="pipeline: pose logs from `pincode simulate` or the fast synthetic writer (large fleets).",
    ),
    click.option(
        "--keep",
        type=click.Choice(["none", "logs", "all"]),
        default="none",
        show_default=True,
        help="pipeline: what each case leaves in --workdir (logs: the pose logs, reused by a later run; all: also "
        "the lake and datasets).",
    ),
    click.option(
        "--profile", default="bench", show_default=True, help="training: the profile whose [model] is trained."
    ),
    click.option(
        "--isa",
        type=click.Choice(["native", "avx2"]),
        default="native",
        show_default=True,
        help="avx2: run again in a child process with torch's kernels held to AVX2 (ATEN_CPU_CAPABILITY=avx2, "
        "ONEDNN_MAX_CPU_ISA=AVX2, MKL_ENABLE_INSTRUCTIONS=AVX2; read when torch is imported), an "
        "approximation of an AVX2-only CPU on an AVX-512 one; the figures say so.",
    ),
    _HISTORY_OPTION,
    click.option(
        "--layout",
        type=click.Choice(["joint", "per_robot"]),
        default=None,
        help="training: model layout (default: the profile's).",
    ),
]
"""The options of ``inference``, ``pipeline``, ``training`` and ``all``, in help order (each kind reads its own)."""


FIGURES_HELP = {
    "inference": "Benchmark inference on this machine (docs/benchmarks.md) and print a table.",
    "pipeline": "Benchmark the pipeline (ingest, dataset) on this machine (docs/benchmarks.md) and print a table.",
    "training": "Benchmark training on this machine (docs/benchmarks.md) and print a table.",
    "all": "Benchmark inference, pipeline and training on this machine (docs/benchmarks.md) and print a table.",
}


def _figures_command(kind: str) -> click.Command:
    """``pincode bench KIND`` for KIND in :data:`KINDS`: :func:`_figures` with :data:`_FIGURE_OPTIONS`."""

    def run(**options) -> None:
        if options["isa"] == "avx2" and not _emulating_avx2():
            _run_with_avx2_kernels()
            return
        load_before, commit = _load(), _commit()
        out = _figures(kind, **{k: v for k, v in options.items() if k not in ("isa", "history")})
        _record(out, options, load_before, quick=options["quick"], commit=commit)

    for option in reversed(_FIGURE_OPTIONS):  # click lists the options in decorator order
        run = option(run)
    return click.command(name=kind, help=FIGURES_HELP[kind])(run)


def _figures(
    kind: str,
    json_path: Path | None,
    quick: bool,
    batch: int | None,
    horizon_s: int | None,
    model_dir: Path | None,
    train_seconds: float | None,
    repeats: int | None,
    threads: int | None,
    workdir: Path | None,
    days_list: str | None,
    robots_list: str | None,
    source: str,
    keep: str,
    profile: str,
    layout: str | None,
) -> dict:
    """Run the benchmarks of ``kind`` (one of :data:`KINDS`), print (and write) their figures, return the JSON."""
    import torch

    from pincode.bench.machine import machine_info
    from pincode.bench.progress import BenchProgress
    from pincode.bench.report import format_tables

    if threads is not None:
        if threads < 1:
            raise PincodeError(f"--threads: must be >= 1, got {threads}")
        torch.set_num_threads(threads)
    for option, value in (("--batch", batch), ("--repeats", repeats)):
        if value is not None and value < 1:
            raise PincodeError(f"{option}: must be >= 1, got {value}")
    out: dict = {"machine": machine_info()}
    if kind in ("inference", "all"):
        from pincode.bench.inference import CHAMPION_PROFILE, InferenceCase, run_inference_bench

        quick_case: dict[str, Any] = (
            dict(batch=16, horizon_s=10, repeats=1, peak_n=256, train_s=2.0, ade_batch=16) if quick else {}
        )
        given: dict[str, Any] = {"batch": batch, "horizon_s": horizon_s, "repeats": repeats, "train_s": train_seconds}
        for option, value in (("--batch", batch), ("--horizon", horizon_s), ("--repeats", repeats)):
            if value is not None and value < 1:
                raise PincodeError(f"{option}: must be >= 1, got {value}")
        if train_seconds is not None and train_seconds < 0:
            raise PincodeError(f"--train-seconds: must be >= 0, got {train_seconds}")
        case = InferenceCase(**{**quick_case, **{k: v for k, v in given.items() if v is not None}})
        trained = None
        if model_dir is not None:
            from pincode.model.artifact import load_artifact

            trained = load_artifact(model_dir)
        out["inference"] = run_inference_bench(
            case,
            quick=quick,
            trained=trained,
            champion=Settings.load(CHAMPION_PROFILE).stage.model,
            progress=BenchProgress("bench inference"),
        )
    if kind in ("pipeline", "all"):
        from pincode.bench.pipeline import run_pipeline_bench

        days = _int_list(days_list, "--days") or ([1, 2] if quick else [1, 3, 7])
        robots = _int_list(robots_list, "--robots") or ([2] if quick else [10, 100])
        with tempfile.TemporaryDirectory(prefix="pincode-bench-") as tmp:
            out["pipeline"] = run_pipeline_bench(
                days,
                robots,
                workdir or Path(tmp),
                quick=quick,
                source=source,
                keep=keep,
                progress=BenchProgress("bench pipeline"),
                simulation=Settings.load("demo").simulate,
            )
    if kind in ("training", "all"):
        from pincode.bench.training import run_training_bench

        out["training"] = run_training_bench(
            Settings.load(profile).stage,
            profile,
            batch=batch if kind == "training" else None,
            quick=quick,
            repeats=repeats or (1 if quick else 3),
            layout=layout,
            progress=BenchProgress("bench training"),
        )
    emit(out, json_path, format_tables(out))
    if json_path is not None and not to_stdout(json_path):
        click.echo(f"wrote {json_path}")
    return out


def _emulating_avx2() -> bool:
    """Whether this process already runs with :data:`pincode.bench.machine.AVX2_EMULATION` set."""
    from pincode.bench.machine import AVX2_EMULATION

    return all(os.environ.get(name) == value for name, value in AVX2_EMULATION.items())


def _run_with_avx2_kernels() -> None:
    """Run this very command again as ``python -m pincode ...`` with the AVX2 variables set (torch reads
    them when it is imported, so they cannot be set in this process); exit with its status."""
    from pincode.bench.machine import AVX2_EMULATION

    ctx = click.get_current_context()
    args = _command_args(ctx)
    click.echo(
        "bench: torch's kernels held to AVX2 (" + " ".join(f"{k}={v}" for k, v in AVX2_EMULATION.items()) + ")",
        err=True,
    )
    done = subprocess.run([sys.executable, "-m", "pincode", *args], env={**os.environ, **AVX2_EMULATION}, check=False)
    ctx.exit(done.returncode)


def _command_args(ctx: click.Context) -> list[str]:
    """The arguments after ``pincode`` that give ``ctx``'s command with its parsed options again."""
    path = ctx.command_path.split()[1:]  # without the program name
    args = list(path)
    for param in ctx.command.params:
        if not isinstance(param, click.Option) or param.name is None:
            continue
        value = ctx.params.get(param.name)
        if value is None or (value == param.default and not param.is_flag):
            continue
        if param.is_flag:
            if value:
                args.append(param.opts[0])
            continue
        args += [param.opts[0], str(value)]
    return args


def _load() -> list[float] | None:
    from pincode.bench.history import load_average

    return load_average()


def _commit() -> tuple[str | None, bool | None]:
    """The source tree's ``(commit, dirty)`` as the run starts (the record names the code that ran)."""
    from pincode.bench.history import git_commit

    return git_commit()


def _record(
    out: dict,
    options: dict,
    load_before: list[float] | None,
    quick: bool,
    commit: tuple[str | None, bool | None] | None = None,
) -> None:
    """Append one history record per bench in ``out`` (``pincode.bench.history``); a quick run only to a
    ``--history`` FILE given, ``--history none`` never."""
    from pincode.bench.history import append_record, history_path, make_record

    given = options.get("history")
    if given == "none" or (quick and given is None):
        return
    path = history_path(given)
    if path is None:
        click.echo("history: not recorded (no source tree here; --history FILE or $PINCODE_BENCH_HISTORY)", err=True)
        return
    kept = {k: (str(v) if isinstance(v, Path) else v) for k, v in options.items() if k != "history"}
    for kind in ("inference", "pipeline", "training", "forecast"):
        if kind in out:
            record = make_record(kind, out[kind], out["machine"], kept, load_before=load_before, commit=commit)
            append_record(path, record)
    click.echo(f"history: recorded in {path}", err=True)


for _kind in KINDS:
    command.add_command(_figures_command(_kind))


@command.command(name="solvers")
@click.option("--profile", default="demo", show_default=True, help="The profile whose [model] is timed.")
@click.option("--batch", type=int, default=32, show_default=True, help="Windows per step.")
@click.option("--horizon", "horizon_s", type=int, default=60, show_default=True, help="Seconds per window.")
@click.option("--repeats", type=int, default=5, show_default=True, help="Timed steps per backend.")
@click.option("--threads", type=int, default=1, show_default=True, help="torch intra-op threads.")
def solvers(profile: str, batch: int, horizon_s: int, repeats: int, threads: int) -> None:
    """Training-step time of the two CDE backends on the profile's model, interleaved in one process."""
    import torch

    from pincode.bench.solvers import solver_step_times

    torch.set_num_threads(threads)
    result = solver_step_times(Settings.load(profile).stage.model, batch, horizon_s, repeats)
    for solver, row in result.items():
        click.echo(
            f"{solver:10s} {row['median_s']:.3f} s/step  {row['windows_per_s']:.1f} windows/s  "
            f"loss {row['loss']:.6f}  speedup {row['speedup']:.2f}x"
        )


@command.command(name="forecast")
@click.option("--model", "models", multiple=True, help="Model folder or training output (repeatable).")
@click.option("--paper", is_flag=True, help="Also the paper-size joint and per_robot models (untrained).")
@click.option("--robots", type=int, default=100, show_default=True, help="Robots per floor.")
@click.option("--horizon", "horizon_s", type=int, default=60, show_default=True, help="Seconds forecast.")
@click.option("--batches", default="1,2,4,8,16,32,64", show_default=True, help="Comma-separated floors per call.")
@click.option("--repeats", type=int, default=5, show_default=True, help="Timed calls per batch (halved above 8).")
@click.option("--threads", type=int, default=2, show_default=True, help="torch intra-op threads.")
@json_option("the figures")
@_HISTORY_OPTION
def forecast(
    models: tuple[str, ...],
    paper: bool,
    robots: int,
    horizon_s: int,
    batches: str,
    repeats: int,
    threads: int,
    json_path: Path | None,
    history: str | None,
) -> None:
    """Forecast latency of a floor and throughput against batch size, end to end through Forecaster."""
    import torch

    from pincode.bench.forecast import paper_models, run_forecast_bench
    from pincode.bench.machine import machine_info
    from pincode.forecast.service import Forecaster

    load_before, commit = _load(), _commit()
    torch.set_num_threads(threads)
    forecasters = {}
    tracking = Settings.load("demo").tracking  # the registry a models:/ URI is read from
    for uri in models:
        f = Forecaster.load(uri, tracking)
        forecasters[f.source] = f
    if paper:
        forecasters.update(paper_models())
    doc = run_forecast_bench(
        forecasters, robots, horizon_s, _int_list(batches, "--batches"), repeats, threads, echo=_echo(json_path)
    )
    emit(doc, json_path, indent=1)
    options = dict(
        models=list(models),
        paper=paper,
        robots=robots,
        horizon_s=horizon_s,
        batches=batches,
        repeats=repeats,
        threads=threads,
        json_path=json_path,
        history=history,
    )
    _record({"machine": machine_info(), "forecast": doc}, options, load_before, quick=False, commit=commit)


@command.command(name="report")
@click.option(
    "--history",
    "history",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="The JSON history (default $PINCODE_BENCH_HISTORY, else docs/benchmarks/history.jsonl of the source tree).",
)
@click.option(
    "--template",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="The page's fixed parts with a <!-- bench-history: KIND --> line per table (default "
    "docs/benchmarks/template.md).",
)
@click.option(
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="The page written (default docs/benchmarks.md of the source tree).",
)
def report(history: Path | None, template: Path | None, out: Path | None) -> None:
    """Regenerate docs/benchmarks.md from the bench history: a row per run, grouped by CPU kind."""
    from pincode.bench.history import history_path
    from pincode.bench.history_doc import DEFAULT_PAGE, DEFAULT_TEMPLATE, regenerate

    path = history_path(history)
    if path is None:
        raise PincodeError("--history: no history given and no source tree here (or set $PINCODE_BENCH_HISTORY)")
    page = out or DEFAULT_PAGE
    count = regenerate(path, template or DEFAULT_TEMPLATE, page)
    click.echo(f"wrote {page} from {count} records of {path}")


def _echo(json_path: Path | None):
    """Progress lines: stdout, or stderr when ``--json -`` keeps stdout for the JSON."""
    return (lambda line: click.echo(line, err=True)) if to_stdout(json_path) else click.echo


def _int_list(text: str | None, option: str) -> list[int]:
    if text is None:
        return []
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError as exc:
        raise PincodeError(f"{option}: expected comma-separated integers, got {text!r}") from exc
    if not values or min(values) < 1:
        raise PincodeError(f"{option}: values must be >= 1, got {text!r}")
    return values
