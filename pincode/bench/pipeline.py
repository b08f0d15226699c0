"""Pipeline benchmark (docs/benchmarks.md): ingest -> validate -> resample -> window for days x robots.

Each case simulates ``days x robots`` of pose logs with ``pincode simulate`` (the embedded source;
kept in ``WORKDIR/pipeline-<days>d-<robots>r/logs`` and reused by a later run with the same
workdir, so a rerun times the pipeline only), ingests them (:func:`pincode.bench.ingest.bench_ingest`,
a child process, so peak memory is its own) into a fresh lake and builds the dataset
(:func:`pincode.bench.dataset.time_build`, another child). Every case uses the same dataset config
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
the JSON's documented keys (docs/benchmarks.md).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import resource
import shutil
import time
from pathlib import Path

import numpy as np

from pincode.bench.dataset import time_build
from pincode.bench.ingest import bench_ingest
from pincode.bench.progress import BenchProgress
from pincode.data.config import DatasetConfig
from pincode.lake.config import IngestConfig
from pincode.lake.duck import connect
from pincode.sqlfiles import sql_string_literal

SIM_MARKER = "simulated.json"
"""Written beside the simulated logs once they are complete: ``{"days", "robots", "seed", "seconds"}``."""


def simulate_source(out: Path, days: int, robots: int, seed: int = 0) -> float:
    """Write ``days x robots`` of simulated logs (demo profile's dynamics) into ``out``; returns seconds."""
    from pincode.config import load_section
    from pincode.sim import simulate
    from pincode.sim.config import SimConfig

    config = load_section("demo", "simulate", SimConfig, robots=robots, days=days, seed=seed)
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


def cached_source(out: Path, days: int, robots: int, seed: int = 0, source: str = "simulate") -> tuple[float, bool]:
    """Pose logs in ``out/poses`` from ``source`` (:data:`SOURCES`), reused when a complete earlier
    run with the same sizes and source left them.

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
    seconds = (simulate_source if source == "simulate" else synthetic_source)(out, days, robots, seed)
    marker.write_text(json.dumps({**want, "seconds": seconds}), encoding="utf-8")
    return seconds, False


def raw_scan_seconds(folder: Path) -> float:
    """Seconds DuckDB takes to scan every Parquet file under ``folder`` (all columns read)."""
    con = connect()
    glob = sql_string_literal(folder / "**" / "*.parquet")
    started = time.monotonic()
    con.sql(
        f"select count(*), sum(x), sum(y), sum(theta), sum(v), sum(omega), count(distinct robot_id), "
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
        for path in sorted((Path(lake) / table).glob("date=*/*.parquet")):
            if path.name.startswith(".") or path.parent.name.startswith("."):
                continue
            digest.update(str(path.relative_to(lake)).encode())
            with open(path, "rb") as handle:
                while block := handle.read(1 << 22):
                    digest.update(block)
    return digest.hexdigest()


def _tree_cpu_s() -> float:
    """User + system seconds of this process's finished children and theirs (the steps' workers)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _steps(logs: Path, lake: Path, datasets: Path, ingest_config: IngestConfig, dataset_config: DatasetConfig) -> dict:
    """Ingest ``logs`` into a fresh ``lake`` and build into a fresh ``datasets``, each in a child process."""
    for stale in (lake, datasets):
        shutil.rmtree(stale, ignore_errors=True)
    cpu0 = _tree_cpu_s()
    ingest = bench_ingest(logs, lake, ingest_config)
    cpu1 = _tree_cpu_s()
    build = time_build(lake, datasets, dataset_config)
    cpu2 = _tree_cpu_s()
    seconds = {f"ingest_{k}": v for k, v in ingest["seconds"].items() if k != "total"}
    seconds.update({f"dataset_{k}": v for k, v in build["seconds"].items() if k != "total"})
    stages = {"ingest": ingest["seconds"]["total"], "dataset": build["seconds"]["total"]}
    return {
        "ingest": ingest,
        "build": build,
        "seconds": seconds,
        "stage_s": stages,
        "total_s": sum(stages.values()),
        "tree_cpu_s": {"ingest": cpu1 - cpu0, "dataset": cpu2 - cpu1},
    }


def run_case(
    days: int, robots: int, workdir: Path, dataset_config: DatasetConfig, source: str = "simulate", workers: int = 2
) -> dict:
    """One ``pipeline.cases`` entry: generate (or reuse) the logs, scan, ingest and build ``days x robots``;
    with ``workers > 1`` the same again with that many worker processes (the entry's ``parallel``)."""
    root = (
        Path(workdir) / f"pipeline-{days}d-{robots}r"
        if source == "simulate"
        else Path(workdir) / f"pipeline-{source}-{days}d-{robots}r"
    )
    simulate_s, reused = cached_source(root / "logs", days, robots, source=source)
    scan_s = raw_scan_seconds(root / "logs" / "poses")
    run = _steps(root / "logs" / "poses", root / "lake", root / "datasets", IngestConfig(), dataset_config)
    ingest, build, total = run["ingest"], run["build"], run["total_s"]
    rows = int(ingest["rows_in"])
    case = {
        "days": days,
        "robots": robots,
        "rows": rows,
        "seconds": run["seconds"],
        "stage_s": run["stage_s"],
        "total_s": total,
        "cpu_s": {"ingest": ingest.get("cpu_s"), "dataset": build.get("cpu_s")},
        "rows_per_s": rows / total if total > 0 else math.nan,
        "peak_rss_mb": max(ingest["peak_rss_mb"], build["peak_rss_mb"]),
        "peak_rss_mb_by_step": {"ingest": ingest["peak_rss_mb"], "dataset": build["peak_rss_mb"]},
        "raw_scan_s": scan_s,
        "raw_scan_rows_per_s": rows / scan_s if scan_s > 0 else math.nan,
        "source": source,
        "simulate_s": simulate_s,
        "simulate_reused": reused,
        "windows": build["windows"],
    }
    if workers > 1:
        case["parallel"] = parallel_case(root, dataset_config, workers, run, lake_content_hash(root / "lake"))
    return case


def parallel_case(root: Path, dataset_config: DatasetConfig, workers: int, serial: dict, serial_hash: str) -> dict:
    """The case's ``parallel`` object: ingest and build of ``root/logs`` with ``workers`` worker
    processes, into ``root/lake`` and ``root/datasets`` again (the serial run's are removed first:
    a month's lake is tens of GB), against ``serial`` (:func:`_steps` of the serial run) and the
    serial lake's :func:`lake_content_hash` ``serial_hash``.

    Returns ``{"workers", "seconds": {STAGE: s}, "stage_s", "total_s", "cpu_s": {step: s of the
    process tree}, "peak_rss_mb_by_step" (the steps' own processes; ingest workers' largest in
    ``ingest_workers_peak_rss_mb``), "speedup" (serial total / parallel total), "same_content_hash",
    "same_dataset_id", "dataset_id"}``.
    """
    run = _steps(
        root / "logs" / "poses",
        root / "lake",
        root / "datasets",
        IngestConfig(workers=workers),
        dataclasses.replace(dataset_config, workers=workers),
    )
    ingest, build = run["ingest"], run["build"]
    return {
        "workers": workers,
        "seconds": run["seconds"],
        "stage_s": run["stage_s"],
        "total_s": run["total_s"],
        "cpu_s": run["tree_cpu_s"],
        "peak_rss_mb_by_step": {"ingest": ingest["peak_rss_mb"], "dataset": build["peak_rss_mb"]},
        "ingest_workers_peak_rss_mb": ingest.get("workers_peak_rss_mb"),
        "speedup": serial["total_s"] / run["total_s"] if run["total_s"] > 0 else math.nan,
        "same_content_hash": lake_content_hash(root / "lake") == serial_hash,
        "same_dataset_id": build["id"] == serial["build"]["id"],
        "dataset_id": build["id"],
    }


def run_pipeline_bench(
    days_list: list[int],
    robots_list: list[int],
    workdir: Path,
    quick: bool = False,
    source: str = "simulate",
    progress: BenchProgress | None = None,
    workers: int = 2,
) -> dict:
    """The ``pipeline`` object of the benchmark JSON (docs/benchmarks.md); ``source`` is one of :data:`SOURCES`.

    ``workers > 1``: each case also runs with that many worker processes (its ``parallel`` object);
    1: serial only. ``progress`` gets a line per case (its seconds and the ETA, estimated from robot-days).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a whole number >= 1 (1: serial only), got {workers!r}")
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
        cases.append(run_case(days, robots, workdir, dataset_config, source, workers=workers))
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
    }


def _main(argv: list[str] | None = None) -> None:
    """``python -m pincode.bench.pipeline --source synthetic --days 1,3,7 --robots 10,100 --workdir W --json F
    [--workers 2]``: the pipeline bench with a choice of log source (the same as ``pincode bench pipeline
    --source``) and of the parallel run's worker count."""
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
    args = parser.parse_args(argv)
    out = {
        "machine": machine_info(),
        "pipeline": run_pipeline_bench(
            [int(d) for d in args.days.split(",")],
            [int(r) for r in args.robots.split(",")],
            args.workdir,
            source=args.source,
            workers=args.workers,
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
