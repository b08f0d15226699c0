"""Timing of the dataset stages (resample, select, series, write) for ``pincode bench`` (DESIGN §8).

:func:`time_build` runs :func:`pincode.data.build.build_dataset` in a fresh Python process so that
its peak resident memory is the build's own, and returns seconds per stage. :func:`bench_case`
does the same on a synthetic lake of ``days x robots`` (:mod:`pincode.data.synthetic`), giving one
entry of the benchmark JSON's ``pipeline.cases`` for the dataset stages.

Run by hand: ``python -m pincode.data.bench LAKE OUT [CONFIG_JSON]`` prints the JSON of one build.
"""

from __future__ import annotations

import dataclasses
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

from pincode.data.config import DatasetConfig


def time_build(lake: str | Path, out_root: str | Path, config: DatasetConfig | None = None,
               timeout_s: float = 7200.0) -> dict:
    """Build the dataset of ``lake`` in a child process; returns its measurements.

    Returns:
        ``{"rows": raw records resampled, "windows": {split: n}, "bytes": dataset bytes,
        "seconds": {"resample", "select", "series", "write", "total"}, "cpu_s": user + system seconds,
        "peak_rss_mb": float,
        "id": dataset id, "built": bool}``.
    """
    config = config or DatasetConfig()
    cmd = [sys.executable, "-m", "pincode.data.bench", str(lake), str(out_root),
           json.dumps(dataclasses.asdict(config))]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"dataset build failed (exit {done.returncode}): {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def bench_case(days: int, robots: int, workdir: str | Path, config: DatasetConfig | None = None,
               seed: int = 0) -> dict:
    """Time the dataset stages on a fresh synthetic lake of ``days x robots`` under ``workdir``.

    Returns a ``pipeline.cases`` entry: ``{"days", "robots", "rows", "seconds": {stage: s},
    "peak_rss_mb", "windows", "bytes", "generate_s"}``.
    """
    from pincode.data.synthetic import write_synthetic_lake

    root = Path(workdir) / f"dataset-bench-{days}d-{robots}r-{seed}"
    started = time.monotonic()
    rows = write_synthetic_lake(root / "lake", days, robots, seed=seed)
    generate_s = time.monotonic() - started
    result = time_build(root / "lake", root / "datasets", config)
    return {"days": days, "robots": robots, "rows": rows, "seconds": result["seconds"],
            "peak_rss_mb": result["peak_rss_mb"], "windows": result["windows"], "bytes": result["bytes"],
            "generate_s": generate_s}


def _main(argv: list[str]) -> None:
    from pincode.data.build import build_dataset

    lake, out = argv[0], argv[1]
    config = DatasetConfig(**json.loads(argv[2])) if len(argv) > 2 else DatasetConfig()
    started = time.monotonic()
    info = build_dataset(lake, out, config)
    manifest = json.loads((info.path / "manifest.json").read_text(encoding="utf-8"))
    seconds = dict(info.seconds)
    seconds["total"] = time.monotonic() - started
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({
        "id": info.id, "built": info.built, "rows": manifest["resample"]["input_rows"] if info.built else None,
        "windows": info.windows, "bytes": info.bytes, "seconds": seconds, "cpu_s": usage.ru_utime + usage.ru_stime,
        "peak_rss_mb": usage.ru_maxrss / 1024.0}))


if __name__ == "__main__":
    _main(sys.argv[1:])
