"""Timing of the dataset stages (resample, select, series, write) for ``pincode bench`` (docs/benchmarks.md).

:func:`time_build` runs :func:`pincode.data.build.build_dataset` in a fresh Python process
(:func:`pincode.bench.child.run_child`) so that its peak resident memory is the build's own, and
returns seconds per stage. :func:`time_resample` runs the resampling alone
(:func:`pincode.data.resample.resample_lake`) the same way, so that the pipeline bench can account
for it as a stage of its own (a build after it finds every day resampled and skips them).

Run by hand: ``python -m pincode.bench.dataset LAKE OUT [CONFIG_JSON]`` prints the JSON of one build,
``python -m pincode.bench.dataset resample LAKE [CONFIG_JSON]`` that of one resampling.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

from pincode.bench.child import emit, run_child, usage
from pincode.data.config import DatasetConfig


def time_build(
    lake: str | Path, out_root: str | Path, config: DatasetConfig | None = None, timeout_s: float = 7200.0
) -> dict:
    """Build the dataset of ``lake`` in a child process; returns its measurements.

    Returns:
        ``{"rows": raw records resampled, "windows": {split: n}, "bytes": dataset bytes,
        "seconds": {"resample", "select", "series", "write", "total"}, "cpu_s": user + system seconds,
        "peak_rss_mb": float,
        "id": dataset id, "built": bool}``.
    """
    config = config or DatasetConfig()
    args = [str(lake), str(out_root), json.dumps(dataclasses.asdict(config))]
    return run_child("pincode.bench.dataset", args, "dataset build", timeout_s)


def time_resample(lake: str | Path, config: DatasetConfig | None = None, timeout_s: float = 7200.0) -> dict:
    """Resample ``lake`` to its ``poses_1hz`` table in a child process; returns its measurements.

    Returns:
        ``{"summary": ResampleSummary.to_dict(), "seconds": {"resample", "total"}, "cpu_s",
        "peak_rss_mb"}`` (``cpu_s``: the child's own user + system seconds; its resampling workers'
        are counted by whoever waits for the child, :mod:`pincode.bench.usage`).
    """
    config = config or DatasetConfig()
    args = ["resample", str(lake), json.dumps(dataclasses.asdict(config))]
    return run_child("pincode.bench.dataset", args, "resample", timeout_s)


def _resample_main(argv: list[str]) -> None:
    from pincode.data.resample import resample_lake

    config = DatasetConfig(**json.loads(argv[1])) if len(argv) > 1 else DatasetConfig()
    started = time.monotonic()
    summary = resample_lake(argv[0], config)
    emit(
        {
            "summary": summary.to_dict(),
            "seconds": {"resample": summary.seconds, "total": time.monotonic() - started},
            **usage(),
        }
    )


def _main(argv: list[str]) -> None:
    if argv and argv[0] == "resample":
        _resample_main(argv[1:])
        return
    from pincode.data.build import build_dataset

    lake, out = argv[0], argv[1]
    config = DatasetConfig(**json.loads(argv[2])) if len(argv) > 2 else DatasetConfig()
    started = time.monotonic()
    info = build_dataset(lake, out, config)
    manifest = json.loads((info.path / "manifest.json").read_text(encoding="utf-8"))
    seconds = dict(info.seconds)
    seconds["total"] = time.monotonic() - started
    emit(
        {
            "id": info.id,
            "built": info.built,
            "rows": manifest["resample"]["input_rows"] if info.built else None,
            "windows": info.windows,
            "bytes": info.bytes,
            "seconds": seconds,
            **usage(),
        }
    )


if __name__ == "__main__":
    _main(sys.argv[1:])
