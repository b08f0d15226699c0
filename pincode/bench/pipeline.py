"""Pipeline benchmark (docs/benchmarks.md): ingest -> validate -> resample -> window for days x robots.

Each case simulates ``days x robots`` of pose logs with ``pincode simulate`` (the embedded source;
written in ``WORKDIR/pipeline-<days>d-<robots>r/logs``; with ``keep`` ``logs`` or ``all`` kept
there and reused by a later run with the same workdir, so a rerun times the pipeline only),
ingests them (:func:`pincode.bench.ingest.bench_ingest`, a child process, so peak memory is its
own) into a fresh lake, resamples it and builds the dataset (two more children). Every case uses the same dataset config
(``train_fraction = 1``, so that a one-day case builds too; the split costs nothing measurable).

Beside each case, the raw scan speed of the same Parquet bytes with DuckDB (``count(*)`` and
``sum`` over every column) is the floor for a scan-bound stage. The growth exponent is the slope
of ``log(seconds)`` against ``log(rows)`` over all cases (1.0 is linear), and separately over
days at each fleet size and over fleet sizes at each day count (``growth_exponents``); the same
fits of CPU seconds (``cpu_growth_exponents``) are the honest ones on a shared machine, where wall
seconds mostly measure the wait for a core.

With ``workers > 1`` (default 2) each case is run a second time, into a fresh lake and datasets
folder, with ``IngestConfig.workers`` and ``DatasetConfig.workers`` set (days published and robot
chunks resampled in worker processes): the case's ``parallel`` object has the same timings, CPU
seconds of the process tree (the step's process and its workers), the speed-up over the serial
run, and whether the two lakes have the same content hash (the bytes of every ``poses`` and
``poses_1hz`` partition) and the two builds the same dataset id. The serial figures stay under
the JSON's documented keys (docs/benchmarks.md). The serial pass is a check, and it doubles a
large case's time (a serial month of 100 robots alone takes longer than 20 minutes on 2 cores):
by default (``serial=None``, ``--serial auto``) it runs only for cases of at most
:data:`SERIAL_MAX_ROBOT_DAYS` robot-days; a larger case runs the parallel pass alone, under the
case's own keys (its ``workers`` says which pass they are, ``serial_skipped`` why).
``--serial yes|no`` forces either.

Where the minutes and bytes go. Each pass runs three child processes, one per stage: ``ingest``
(:func:`pincode.bench.ingest.bench_ingest`), ``resample`` (:func:`pincode.bench.dataset.time_resample`:
the lake's ``poses_1hz``) and ``dataset`` (:func:`pincode.bench.dataset.time_build`: the build
after resampling, which finds every day resampled: window selection, series, deployable inputs,
write, calibration, plan reading). ``stage_s["dataset"]`` is resample + dataset (as before the
split). Each case (and its ``parallel``) carries ``stages: {stage: usage}`` for ``logs`` (writing
or reusing the pose logs, in this process; the case's only), ``scan`` (the raw scan, in this
process; the case's only; not a pipeline stage), ``ingest``, ``resample``, ``dataset``, each usage
being :func:`pincode.bench.usage.stage_usage`:

- ``wall_s``; ``cpu_s`` (user + system of the stage's process tree, workers included);
  ``cores_busy`` (``cpu_s / wall_s``); ``off_cpu_s`` (``wall_s - cpu_s / cores``, at least 0:
  waiting for a core or the disk, or a serial part leaving a core idle);
- ``read_bytes``, ``write_bytes`` (block layer), ``rchar``, ``wchar`` (read/write calls),
  ``cancelled_write_bytes`` [bytes], of the process tree;
- machine-wide over the stage: ``io_pressure_some_s``, ``io_pressure_full_s``,
  ``cpu_pressure_some_s`` (``/proc/pressure``), ``iowait_s`` (``/proc/stat``), ``load_avg_1m``
  ``[start, end]``: the I/O-wait estimate and how shared the machine was;
- ``peak_rss_mb`` (the stage's own process; None for ``logs``), ``disk_bytes`` (the case folder
  on disk after the stage), ``reused`` (``logs`` only).

Beside them: ``content_hash`` (:func:`lake_content_hash`) and ``dataset_id`` of the case's pass (to
compare runs across commits), ``disk_bytes_by_folder`` (``{".", "logs", "logs/poses", "lake",
"lake/landed", "lake/poses", "lake/poses_1hz", "datasets", ...}``: bytes on disk at the end, before
cleaning up), ``disk_peak_bytes`` (the largest ``disk_bytes`` after any stage), ``keep`` and
``disk_left_bytes`` (what the cleanup left). Cleaning up (:func:`clean_case`, ``--keep``, default
``none``): the lake and datasets always go unless ``all``; the logs stay (and are reused by a later
run with the same sizes and source) with ``logs`` or ``all``; with ``none`` they go right after the
case's last ingest (so the peak disk holds the lake and datasets, not the logs too).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import shutil
import time
from pathlib import Path

import numpy as np

from pincode.bench.dataset import time_build, time_resample
from pincode.bench.ingest import bench_ingest
from pincode.bench.progress import BenchProgress
from pincode.bench.usage import disk_bytes, folder_sizes, snapshot, stage_usage
from pincode.core.sqlfiles import sql_string_literal
from pincode.data.config import DatasetConfig
from pincode.lake.config import IngestConfig
from pincode.lake.duck import connect
from pincode.lake.layout import DAY_GLOB
from pincode.sim.config import SimConfig

SIM_MARKER = "simulated.json"
"""Written beside the simulated logs once they are complete: ``{"days", "robots", "seed", "seconds"}``."""


def simulate_source(out: Path, days: int, robots: int, seed: int = 0, simulation: SimConfig | None = None) -> float:
    """Write ``days x robots`` of simulated logs into ``out``: ``simulation``'s dynamics (``pincode bench``
    passes the demo profile's ``[simulate]``; None: ``SimConfig()``) with its ``robots``, ``days`` and
    ``seed`` replaced; returns seconds."""
    from pincode.sim import simulate

    config = dataclasses.replace(simulation or SimConfig(), robots=robots, days=days, seed=seed)
    started = time.monotonic()
    simulate(config, out)
    return time.monotonic() - started


SOURCES = ("simulate", "synthetic")
"""Where a case's pose logs come from: ``pincode simulate`` (the fleet model; slow for 100 robots,
about 6 min per simulated day on the shared 2-core machine) or
:func:`pincode.bench.synthetic.write_landing_files` (smooth random drives, 86400 records per robot-day,
0.4 % duplicates, a few corrupt rows; seconds per day)."""


def synthetic_source(out: Path, days: int, robots: int, seed: int = 0) -> float:
    """Write ``days x robots`` of synthetic landing files into ``out/poses``; returns seconds."""
    from pincode.bench.synthetic import write_landing_files

    started = time.monotonic()
    write_landing_files(out / "poses", days, robots, seed=seed)
    return time.monotonic() - started


def cached_source(
    out: Path, days: int, robots: int, seed: int = 0, source: str = "simulate", simulation: SimConfig | None = None
) -> tuple[float, bool]:
    """Pose logs in ``out/poses`` from ``source`` (:data:`SOURCES`; ``simulate`` draws ``simulation``'s
    dynamics, :func:`simulate_source`), reused when a complete earlier run with the same sizes and source left them.

    Returns ``(generation seconds, reused)``; the seconds are the original run's when reused.
    """
    if source not in SOURCES:
        raise ValueError(f"source must be one of {', '.join(SOURCES)}, got {source!r}")
    marker = out / SIM_MARKER
    want = {"days": days, "robots": robots, "seed": seed, "source": source}
    try:
        found = json.loads(marker.read_text(encoding="utf-8"))
        found.setdefault("source", "simulate")  # markers written before the source option
        if {k: found.get(k) for k in want} == want and (out / "poses").is_dir():
            return float(found["seconds"]), True
    except (OSError, ValueError, KeyError, TypeError):
        pass
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    if source == "simulate":
        seconds = simulate_source(out, days, robots, seed, simulation)
    else:
        seconds = synthetic_source(out, days, robots, seed)
    marker.write_text(json.dumps({**want, "seconds": seconds}), encoding="utf-8")
    return seconds, False


def raw_scan_seconds(folder: Path) -> float:
    """Seconds DuckDB takes to scan every Parquet file under ``folder`` (all columns read).

    ``min``/``max`` of ``robot_id``, not ``count(distinct robot_id)``: DuckDB's distinct count held
    about 1.5 GB per 26 M rows (14 GB for a month of 100 robots, which thrashed a 24 GB machine for
    ten minutes), the extremes read the same column in constant memory.
    """
    con = connect()
    glob = sql_string_literal(folder / "**" / "*.parquet")
    started = time.monotonic()
    con.sql(
        f"select count(*), sum(x), sum(y), sum(theta), sum(v), sum(omega), min(robot_id), max(robot_id), "
        f"max(ts) from read_parquet({glob})"
    ).fetchall()
    return time.monotonic() - started


def growth_exponent(rows: list[int], seconds: list[float]) -> float | None:
    """Least-squares slope of log(seconds) on log(rows); None with fewer than two distinct sizes."""
    if len(set(rows)) < 2:
        return None
    slope, _ = np.polyfit(np.log(rows), np.log(seconds), 1)
    return float(slope)


def _cpu_total(case: dict) -> float | None:
    cpu = case.get("cpu_s") or {}
    values = list(cpu.values())
    return float(sum(values)) if values and all(v is not None for v in values) else None


def growth_exponents(cases: list[dict], cost=lambda case: case["total_s"]) -> dict:
    """Exponents of ``cost(case)`` (default wall ``total_s``) vs rows: ``{"all", "days": {robots: e},
    "robots": {days: e}}``.

    ``days`` fits the cases of one fleet size (time vs days), ``robots`` those of one day count;
    groups with fewer than two sizes are left out.
    """
    out: dict = {"all": growth_exponent([c["rows"] for c in cases], [cost(c) for c in cases]), "days": {}, "robots": {}}
    for key, other in (("days", "robots"), ("robots", "days")):
        for value in sorted({c[other] for c in cases}):
            group = [c for c in cases if c[other] == value]
            exponent = growth_exponent([c["rows"] for c in group], [cost(c) for c in group])
            if exponent is not None:
                out[key][str(value)] = exponent
    return out


def lake_content_hash(lake: Path, tables: tuple[str, ...] = ("poses", "poses_1hz")) -> str:
    """SHA-256 (hex) of the relative path and bytes of every published Parquet file of ``tables``
    (hidden staging names skipped; the quarantine is left out: its rows name the run)."""
    digest = hashlib.sha256()
    for table in tables:
        for path in sorted((Path(lake) / table).glob(f"{DAY_GLOB}/*.parquet")):
            if path.name.startswith(".") or path.parent.name.startswith("."):
                continue
            digest.update(str(path.relative_to(lake)).encode())
            with open(path, "rb") as handle:
                while block := handle.read(1 << 22):
                    digest.update(block)
    return digest.hexdigest()


def format_stage(name: str, usage: dict) -> str:
    """One line of a stage's usage (:func:`_timed_stage`), for the progress stream."""
    gb = 1e9

    def size(value: int | None) -> str:
        return "?" if value is None else f"{value / gb:.2f} GB"

    load = usage.get("load_avg_1m") or [None, None]
    return (
        f"{name}: {usage['wall_s']:.1f} s wall, {usage['cpu_s']:.1f} s CPU ({usage['cores_busy'] or 0:.2f} cores), "
        f"off-CPU {usage['off_cpu_s']:.1f} s, I/O pressure {usage['io_pressure_some_s'] or 0:.1f} s, "
        f"wrote {size(usage['write_bytes'])}, read {size(usage['read_bytes'])}, "
        f"folder {size(usage['disk_bytes'])}, load {load[0]} -> {load[1]}"
    )


def _timed_stage(root: Path, progress: BenchProgress | None, name: str, step, *args) -> tuple[dict, dict]:
    """Run ``step(*args)`` (a child-process step) and account for it: ``(its result, its usage)``,
    the usage being :func:`pincode.bench.usage.stage_usage` plus the child's ``peak_rss_mb`` and
    the case folder's ``disk_bytes`` after the stage; ``progress`` gets a line (:func:`format_stage`)."""
    before = snapshot()
    result = step(*args)
    usage = stage_usage(before, snapshot())
    usage["peak_rss_mb"] = result.get("peak_rss_mb")
    usage["disk_bytes"] = disk_bytes(root)
    if progress is not None:
        progress.note(format_stage(name, usage))
    return result, usage


def _steps(
    root: Path,
    logs: Path,
    lake: Path,
    datasets: Path,
    ingest_config: IngestConfig,
    dataset_config: DatasetConfig,
    progress: BenchProgress | None = None,
    drop_logs: bool = False,
) -> dict:
    """Ingest ``logs`` into a fresh ``lake``, resample it and build into a fresh ``datasets``, each
    in a child process, each accounted for (:func:`_timed_stage`); ``drop_logs``: remove ``logs``
    once ingested (nothing after the ingest reads them: the case's peak disk is a copy lower)."""
    for stale in (lake, datasets):
        shutil.rmtree(stale, ignore_errors=True)
    tag = f"{root.name} workers={ingest_config.workers}"
    ingest, ingest_usage = _timed_stage(root, progress, f"{tag} ingest", bench_ingest, logs, lake, ingest_config)
    if drop_logs:
        shutil.rmtree(logs.parent, ignore_errors=True)
    resample, resample_usage = _timed_stage(root, progress, f"{tag} resample", time_resample, lake, dataset_config)
    build, build_usage = _timed_stage(root, progress, f"{tag} dataset", time_build, lake, datasets, dataset_config)
    seconds = {f"ingest_{k}": v for k, v in ingest["seconds"].items() if k != "total"}
    seconds["dataset_resample"] = resample["seconds"]["resample"]
    seconds.update({f"dataset_{k}": v for k, v in build["seconds"].items() if k not in ("total", "resample")})
    seconds["dataset_resample_check"] = build["seconds"]["resample"]  # the build finds every day resampled
    stages = {
        "ingest": ingest["seconds"]["total"],
        "dataset": resample["seconds"]["total"] + build["seconds"]["total"],
    }
    if build.get("rows") is None:
        build["rows"] = resample["summary"]["input_rows"]
    return {
        "ingest": ingest,
        "resample": resample,
        "build": build,
        "seconds": seconds,
        "stage_s": stages,
        "total_s": sum(stages.values()),
        "tree_cpu_s": {
            "ingest": ingest_usage["cpu_s"],
            "dataset": resample_usage["cpu_s"] + build_usage["cpu_s"],
        },
        "stages": {"ingest": ingest_usage, "resample": resample_usage, "dataset": build_usage},
        "content_hash": lake_content_hash(lake),
        "dataset_id": build["id"],
    }


SERIAL_MAX_ROBOT_DAYS = 300
"""Largest case (days x robots) whose serial comparison pass runs by default (3 days of 100 robots)."""

KEEP = ("none", "logs", "all")
"""What a case leaves in its folder: nothing (default), the pose logs (reused by a later run with
the same sizes and source), or everything (logs, lake, datasets)."""


def case_root(workdir: Path, days: int, robots: int, source: str) -> Path:
    """The folder of one case: ``WORKDIR/pipeline-<days>d-<robots>r`` (``pipeline-<source>-...``
    for a source other than ``simulate``)."""
    name = f"pipeline-{days}d-{robots}r" if source == "simulate" else f"pipeline-{source}-{days}d-{robots}r"
    return Path(workdir) / name


def clean_case(root: Path, keep: str) -> int:
    """Remove what ``keep`` (:data:`KEEP`) does not keep of a case folder; returns its disk bytes after."""
    if keep not in KEEP:
        raise ValueError(f"keep must be one of {', '.join(KEEP)}, got {keep!r}")
    if keep != "all":
        for bulky in ("lake", "datasets"):
            shutil.rmtree(root / bulky, ignore_errors=True)
    if keep == "none":
        shutil.rmtree(root, ignore_errors=True)
    return disk_bytes(root)


def run_case(
    days: int,
    robots: int,
    workdir: Path,
    dataset_config: DatasetConfig,
    source: str = "simulate",
    workers: int = 2,
    serial: bool | None = None,
    keep: str = "none",
    progress: BenchProgress | None = None,
    simulation: SimConfig | None = None,
) -> dict:
    """One ``pipeline.cases`` entry: generate (or reuse) the logs, scan, ingest, resample and build
    ``days x robots``; with ``workers > 1`` the same again with that many worker processes (the
    entry's ``parallel``), or with ``serial`` False (None: when the case is larger than
    :data:`SERIAL_MAX_ROBOT_DAYS`) that run alone (the entry's own figures, no ``parallel``). Then
    the folder is cleaned up as ``keep`` says (:func:`clean_case`). ``simulation``: the ``[simulate]``
    whose dynamics the ``simulate`` source draws (:func:`simulate_source`)."""
    if keep not in KEEP:
        raise ValueError(f"keep must be one of {', '.join(KEEP)}, got {keep!r}")
    skipped = None
    if workers == 1:
        serial = True
    elif serial is None:
        serial = days * robots <= SERIAL_MAX_ROBOT_DAYS
        if not serial:
            skipped = f"{days * robots} robot-days > {SERIAL_MAX_ROBOT_DAYS}: the {workers}-worker pass alone"
    root = case_root(workdir, days, robots, source)
    try:
        before = snapshot()
        simulate_s, reused = cached_source(root / "logs", days, robots, source=source, simulation=simulation)
        logs_usage = stage_usage(before, snapshot())
        logs_usage.update(reused=reused, peak_rss_mb=None, disk_bytes=disk_bytes(root))
        if progress is not None:
            progress.note(format_stage(f"{root.name} logs ({'reused' if reused else source})", logs_usage))
        before = snapshot()
        scan_s = raw_scan_seconds(root / "logs" / "poses")
        scan_usage = stage_usage(before, snapshot())
        scan_usage.update(peak_rss_mb=None, disk_bytes=disk_bytes(root))
        if progress is not None:
            progress.note(format_stage(f"{root.name} raw scan", scan_usage))
        first_workers = 1 if serial else workers
        run = _steps(
            root,
            root / "logs" / "poses",
            root / "lake",
            root / "datasets",
            IngestConfig(workers=first_workers),
            dataclasses.replace(dataset_config, workers=first_workers),
            progress,
            drop_logs=keep == "none" and not (workers > 1 and serial),
        )
        ingest, build, total = run["ingest"], run["build"], run["total_s"]
        rows = int(ingest["rows_in"])
        case = {
            "days": days,
            "robots": robots,
            "rows": rows,
            "workers": first_workers,
            "seconds": run["seconds"],
            "stage_s": run["stage_s"],
            "total_s": total,
            "cpu_s": {
                "ingest": ingest.get("cpu_s"),
                "dataset": _sum_or_none(run["resample"].get("cpu_s"), build.get("cpu_s")),
            },
            "tree_cpu_s": run["tree_cpu_s"],
            "stages": {"logs": logs_usage, "scan": scan_usage, **run["stages"]},
            "rows_per_s": rows / total if total > 0 else math.nan,
            "peak_rss_mb": max(ingest["peak_rss_mb"], run["resample"]["peak_rss_mb"], build["peak_rss_mb"]),
            "peak_rss_mb_by_step": {
                "ingest": ingest["peak_rss_mb"],
                "dataset": max(run["resample"]["peak_rss_mb"], build["peak_rss_mb"]),
            },
            "raw_scan_s": scan_s,
            "raw_scan_rows_per_s": rows / scan_s if scan_s > 0 else math.nan,
            "source": source,
            "simulate_s": simulate_s,
            "simulate_reused": reused,
            "windows": build["windows"],
            "content_hash": run["content_hash"],
            "dataset_id": run["dataset_id"],
            "serial_skipped": skipped if skipped else (None if serial else "asked (serial=False)"),
        }
        if workers > 1 and serial:
            case["parallel"] = parallel_case(root, dataset_config, workers, run, progress, drop_logs=keep == "none")
        case["disk_bytes_by_folder"] = folder_sizes(root)
        case["disk_peak_bytes"] = max(
            [stage["disk_bytes"] for stage in case["stages"].values()]
            + [stage["disk_bytes"] for stage in case.get("parallel", {}).get("stages", {}).values()]
        )
    except BaseException:
        clean_case(root, keep)  # a failed or interrupted case cleans up too
        raise
    case["keep"] = keep
    case["disk_left_bytes"] = clean_case(root, keep)
    return case


def _sum_or_none(*values: float | None) -> float | None:
    return None if any(v is None for v in values) else float(sum(values))  # type: ignore[arg-type]


def parallel_case(
    root: Path,
    dataset_config: DatasetConfig,
    workers: int,
    serial: dict,
    progress: BenchProgress | None = None,
    drop_logs: bool = False,
) -> dict:
    """The case's ``parallel`` object: ingest, resample and build of ``root/logs`` with ``workers``
    worker processes, into ``root/lake`` and ``root/datasets`` again (the serial run's are removed
    first: a month's lake is tens of GB), against ``serial`` (:func:`_steps` of the serial run).

    Returns ``{"workers", "seconds": {STAGE: s}, "stage_s", "total_s", "cpu_s": {step: s of the
    process tree}, "stages": {stage: usage}, "peak_rss_mb_by_step" (the steps' own processes;
    ingest workers' largest in ``ingest_workers_peak_rss_mb``), "speedup" (serial total / parallel
    total), "same_content_hash", "same_dataset_id", "content_hash", "dataset_id"}``.
    """
    run = _steps(
        root,
        root / "logs" / "poses",
        root / "lake",
        root / "datasets",
        IngestConfig(workers=workers),
        dataclasses.replace(dataset_config, workers=workers),
        progress,
        drop_logs=drop_logs,
    )
    ingest, build = run["ingest"], run["build"]
    return {
        "workers": workers,
        "seconds": run["seconds"],
        "stage_s": run["stage_s"],
        "total_s": run["total_s"],
        "cpu_s": run["tree_cpu_s"],
        "stages": run["stages"],
        "peak_rss_mb_by_step": {
            "ingest": ingest["peak_rss_mb"],
            "dataset": max(run["resample"]["peak_rss_mb"], build["peak_rss_mb"]),
        },
        "ingest_workers_peak_rss_mb": ingest.get("workers_peak_rss_mb"),
        "speedup": serial["total_s"] / run["total_s"] if run["total_s"] > 0 else math.nan,
        "same_content_hash": run["content_hash"] == serial["content_hash"],
        "same_dataset_id": run["dataset_id"] == serial["dataset_id"],
        "content_hash": run["content_hash"],
        "dataset_id": run["dataset_id"],
    }


def run_pipeline_bench(
    days_list: list[int],
    robots_list: list[int],
    workdir: Path,
    quick: bool = False,
    source: str = "simulate",
    progress: BenchProgress | None = None,
    workers: int = 2,
    serial: bool | None = None,
    keep: str = "none",
    simulation: SimConfig | None = None,
) -> dict:
    """The ``pipeline`` object of the benchmark JSON (docs/benchmarks.md); ``source`` is one of :data:`SOURCES`.

    ``workers > 1``: each case also runs with that many worker processes (its ``parallel`` object),
    or only so with ``serial`` False (no serial run, no ``parallel`` object: half the time of a
    large case, without the serial-vs-parallel check); None (default): False for the cases larger
    than :data:`SERIAL_MAX_ROBOT_DAYS` robot-days; 1: serial only. ``keep`` (:data:`KEEP`):
    what each case leaves in ``workdir``. ``simulation``: the ``[simulate]`` whose dynamics the ``simulate``
    source draws (``pincode bench`` passes the demo profile's; robots, days and seed are each case's).
    ``progress`` gets a line per case (its seconds and the
    ETA, estimated from robot-days).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a whole number >= 1 (1: serial only), got {workers!r}")
    if keep not in KEEP:
        raise ValueError(f"keep must be one of {', '.join(KEEP)}, got {keep!r}")
    workdir = Path(workdir)
    if quick:
        dataset_config = DatasetConfig(window_s=60, slide_s=10, top_n=2, train_fraction=1.0)
    else:
        dataset_config = DatasetConfig(train_fraction=1.0)
    plan = [(days, robots) for robots in robots_list for days in days_list]
    progress = progress or BenchProgress("bench pipeline", enabled=False)
    for days, robots in plan:
        progress.plan(f"{days} d x {robots} robots", 1, work=days * robots)
    cases = []
    for days, robots in plan:
        started = time.perf_counter()
        cases.append(
            run_case(
                days,
                robots,
                workdir,
                dataset_config,
                source,
                workers=workers,
                serial=serial,
                keep=keep,
                progress=progress,
                simulation=simulation,
            )
        )
        parallel = cases[-1].get("parallel")
        note = f"({cases[-1]['rows']:,} rows" + (
            f"; serial {cases[-1]['total_s']:.1f} s, {workers} workers {parallel['total_s']:.1f} s)"
            if parallel
            else ")"
        )
        progress.done(f"{days} d x {robots} robots", time.perf_counter() - started, note=note)
    exponents = growth_exponents(cases)
    with_cpu = [c for c in cases if _cpu_total(c) is not None]
    cpu_exponents = growth_exponents(with_cpu, _cpu_total) if len(with_cpu) == len(cases) and cases else None
    return {
        "cases": cases,
        "growth_exponent": exponents["all"],
        "growth_exponents": exponents,
        "cpu_growth_exponents": cpu_exponents,
        "quick": quick,
        "source": source,
        "workers": workers,
        "serial": serial,
        "keep": keep,
    }


def _main(argv: list[str] | None = None) -> None:
    """``python -m pincode.bench.pipeline --source synthetic --days 1,3,7 --robots 10,100 --workdir W --json F
    [--workers 2] [--serial auto|yes|no] [--keep none|logs|all]``: the pipeline bench with a choice of log source
    (the same as ``pincode bench pipeline --source``), of the parallel run's worker count, of
    skipping the serial run and of what stays in the work folder."""
    import argparse

    from pincode.bench.machine import machine_info
    from pincode.bench.report import format_tables

    parser = argparse.ArgumentParser(prog="python -m pincode.bench.pipeline")
    parser.add_argument("--source", choices=SOURCES, default="simulate")
    parser.add_argument("--days", default="1,3,7")
    parser.add_argument("--robots", default="10,100")
    parser.add_argument("--workdir", type=Path, required=True)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--workers", type=int, default=2, help="worker processes of the parallel run (1: serial only)")
    parser.add_argument(
        "--serial",
        choices=("auto", "yes", "no"),
        default="auto",
        help=f"with --workers > 1, also a serial pass to compare (auto: for cases up to {SERIAL_MAX_ROBOT_DAYS} "
        "robot-days)",
    )
    parser.add_argument(
        "--keep", choices=KEEP, default="none", help="what each case leaves in the work folder (default: nothing)"
    )
    args = parser.parse_args(argv)
    out = {
        "machine": machine_info(),
        "pipeline": run_pipeline_bench(
            [int(d) for d in args.days.split(",")],
            [int(r) for r in args.robots.split(",")],
            args.workdir,
            source=args.source,
            workers=args.workers,
            serial={"auto": None, "yes": True, "no": False}[args.serial],
            keep=args.keep,
            progress=BenchProgress("bench pipeline"),
        ),
    }
    print(format_tables(out))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    _main()
