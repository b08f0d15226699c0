"""Pipeline benchmark (DESIGN §8): ingest -> validate -> resample -> window for days x robots.

Each case simulates ``days x robots`` of pose logs with ``pincode simulate`` (the embedded source),
ingests them (:func:`pincode.lake.bench.bench_ingest`, a child process, so peak memory is its own)
and builds the dataset (:func:`pincode.data.bench.time_build`, another child). Beside each case, the
raw scan speed of the same Parquet bytes with DuckDB (``count(*)`` and ``sum`` over every column) is
the floor for a scan-bound stage. The growth exponent is the slope of ``log(seconds)`` against
``log(rows)`` over the cases (1.0 is linear).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from pincode.data.bench import time_build
from pincode.data.config import DatasetConfig
from pincode.lake.bench import bench_ingest
from pincode.lake.duck import connect
from pincode.sqlfiles import sql_string_literal


def simulate_source(out: Path, days: int, robots: int, seed: int = 0) -> float:
    """Write ``days x robots`` of simulated logs (demo profile's dynamics) into ``out``; returns seconds."""
    from pincode.config import load_section
    from pincode.sim import simulate
    from pincode.sim.config import SimConfig

    config = load_section("demo", "simulate", SimConfig, robots=robots, days=days, seed=seed)
    started = time.monotonic()
    simulate(config, out)
    return time.monotonic() - started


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


def run_pipeline_bench(days_list: list[int], robots_list: list[int], workdir: Path, quick: bool = False) -> dict:
    """The ``pipeline`` object of the benchmark JSON (DESIGN §8)."""
    workdir = Path(workdir)
    dataset_config = DatasetConfig(window_s=60, slide_s=10, top_n=2, train_fraction=1.0) if quick else DatasetConfig()
    cases = []
    for robots in robots_list:
        for days in days_list:
            root = workdir / f"pipeline-{days}d-{robots}r"
            simulate_s = simulate_source(root / "logs", days, robots)
            scan_s = raw_scan_seconds(root / "logs" / "poses")
            ingest = bench_ingest(root / "logs" / "poses", root / "lake")
            build = time_build(root / "lake", root / "datasets", dataset_config)
            seconds = {f"ingest_{k}": v for k, v in ingest["seconds"].items() if k != "total"}
            seconds.update({f"dataset_{k}": v for k, v in build["seconds"].items() if k != "total"})
            total = ingest["seconds"]["total"] + build["seconds"]["total"]
            rows = int(ingest["rows_in"])
            cases.append({
                "days": days, "robots": robots, "rows": rows, "seconds": seconds, "total_s": total,
                "rows_per_s": rows / total if total > 0 else math.nan,
                "peak_rss_mb": max(ingest["peak_rss_mb"], build["peak_rss_mb"]),
                "peak_rss_mb_by_step": {"ingest": ingest["peak_rss_mb"], "dataset": build["peak_rss_mb"]},
                "raw_scan_s": scan_s, "raw_scan_rows_per_s": rows / scan_s if scan_s > 0 else math.nan,
                "simulate_s": simulate_s, "windows": build["windows"],
            })
    exponent = growth_exponent([c["rows"] for c in cases], [c["total_s"] for c in cases])
    return {"cases": cases, "growth_exponent": exponent, "quick": quick}
