"""Pipeline benchmark (DESIGN §8): ingest -> validate -> resample -> window for days x robots.

Each case simulates ``days x robots`` of pose logs with ``pincode simulate`` (the embedded source;
kept in ``WORKDIR/pipeline-<days>d-<robots>r/logs`` and reused by a later run with the same
workdir, so a rerun times the pipeline only), ingests them (:func:`pincode.lake.bench.bench_ingest`,
a child process, so peak memory is its own) into a fresh lake and builds the dataset
(:func:`pincode.data.bench.time_build`, another child). Every case uses the same dataset config
(``train_fraction = 1``, so that a one-day case builds too; the split costs nothing measurable).

Beside each case, the raw scan speed of the same Parquet bytes with DuckDB (``count(*)`` and
``sum`` over every column) is the floor for a scan-bound stage. The growth exponent is the slope
of ``log(seconds)`` against ``log(rows)`` over all cases (1.0 is linear), and separately over
days at each fleet size and over fleet sizes at each day count (``growth_exponents``); the same
fits of CPU seconds (``cpu_growth_exponents``) are the honest ones on a shared machine, where wall
seconds mostly measure the wait for a core.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

import numpy as np

from pincode.bench.progress import BenchProgress
from pincode.data.bench import time_build
from pincode.data.config import DatasetConfig
from pincode.lake.bench import bench_ingest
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
:func:`pincode.lake.bench.write_landing_files` (smooth random drives, 86400 records per robot-day,
0.4 % duplicates, a few corrupt rows; seconds per day)."""


def synthetic_source(out: Path, days: int, robots: int, seed: int = 0) -> float:
    """Write ``days x robots`` of synthetic landing files into ``out/poses``; returns seconds."""
    from pincode.lake.bench import write_landing_files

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
    con.sql(f"select count(*), sum(x), sum(y), sum(theta), sum(v), sum(omega), count(distinct robot_id), "
            f"max(ts) from read_parquet({glob})").fetchall()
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
    out: dict = {"all": growth_exponent([c["rows"] for c in cases], [cost(c) for c in cases]),
                 "days": {}, "robots": {}}
    for key, other in (("days", "robots"), ("robots", "days")):
        for value in sorted({c[other] for c in cases}):
            group = [c for c in cases if c[other] == value]
            exponent = growth_exponent([c["rows"] for c in group], [cost(c) for c in group])
            if exponent is not None:
                out[key][str(value)] = exponent
    return out


def run_case(days: int, robots: int, workdir: Path, dataset_config: DatasetConfig, source: str = "simulate") -> dict:
    """One ``pipeline.cases`` entry: generate (or reuse) the logs, scan, ingest and build ``days x robots``."""
    root = Path(workdir) / f"pipeline-{days}d-{robots}r" if source == "simulate" else \
        Path(workdir) / f"pipeline-{source}-{days}d-{robots}r"
    simulate_s, reused = cached_source(root / "logs", days, robots, source=source)
    for stale in (root / "lake", root / "datasets"):
        shutil.rmtree(stale, ignore_errors=True)
    scan_s = raw_scan_seconds(root / "logs" / "poses")
    ingest = bench_ingest(root / "logs" / "poses", root / "lake")
    build = time_build(root / "lake", root / "datasets", dataset_config)
    seconds = {f"ingest_{k}": v for k, v in ingest["seconds"].items() if k != "total"}
    seconds.update({f"dataset_{k}": v for k, v in build["seconds"].items() if k != "total"})
    stages = {"ingest": ingest["seconds"]["total"], "dataset": build["seconds"]["total"]}
    total = sum(stages.values())
    rows = int(ingest["rows_in"])
    return {
        "days": days, "robots": robots, "rows": rows, "seconds": seconds, "stage_s": stages, "total_s": total,
        "cpu_s": {"ingest": ingest.get("cpu_s"), "dataset": build.get("cpu_s")},
        "rows_per_s": rows / total if total > 0 else math.nan,
        "peak_rss_mb": max(ingest["peak_rss_mb"], build["peak_rss_mb"]),
        "peak_rss_mb_by_step": {"ingest": ingest["peak_rss_mb"], "dataset": build["peak_rss_mb"]},
        "raw_scan_s": scan_s, "raw_scan_rows_per_s": rows / scan_s if scan_s > 0 else math.nan,
        "source": source, "simulate_s": simulate_s, "simulate_reused": reused, "windows": build["windows"],
    }


def run_pipeline_bench(days_list: list[int], robots_list: list[int], workdir: Path, quick: bool = False,
                       source: str = "simulate", progress: BenchProgress | None = None) -> dict:
    """The ``pipeline`` object of the benchmark JSON (DESIGN §8); ``source`` is one of :data:`SOURCES`.

    ``progress`` gets a line per case (its seconds and the ETA, estimated from robot-days).
    """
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
        cases.append(run_case(days, robots, workdir, dataset_config, source))
        progress.done(f"{days} d x {robots} robots", time.perf_counter() - started,
                      note=f"({cases[-1]['rows']:,} rows)")
    exponents = growth_exponents(cases)
    with_cpu = [c for c in cases if _cpu_total(c) is not None]
    cpu_exponents = growth_exponents(with_cpu, _cpu_total) if len(with_cpu) == len(cases) and cases else None
    return {"cases": cases, "growth_exponent": exponents["all"], "growth_exponents": exponents,
            "cpu_growth_exponents": cpu_exponents, "quick": quick, "source": source}


def _main(argv: list[str] | None = None) -> None:
    """``python -m pincode.bench.pipeline --source synthetic --days 1,3,7 --robots 10,100 --workdir W --json F``:
    the pipeline bench with a choice of log source (the same as ``pincode bench pipeline --source``)."""
    import argparse

    from pincode.bench.machine import machine_info
    from pincode.bench.report import format_tables

    parser = argparse.ArgumentParser(prog="python -m pincode.bench.pipeline")
    parser.add_argument("--source", choices=SOURCES, default="simulate")
    parser.add_argument("--days", default="1,3,7")
    parser.add_argument("--robots", default="10,100")
    parser.add_argument("--workdir", type=Path, required=True)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    out = {"machine": machine_info(), "pipeline": run_pipeline_bench(
        [int(d) for d in args.days.split(",")], [int(r) for r in args.robots.split(",")], args.workdir,
        source=args.source)}
    print(format_tables(out))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    _main()
