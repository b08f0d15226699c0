"""Timing of the dataset stages (resample, select, series, write) for ``pincode bench`` (docs/benchmarks.md).

:func:`time_build` runs :func:`pincode.data.build.build_dataset` in a fresh Python process
(:func:`pincode.bench.child.run_child`) so that its peak resident memory is the build's own, and
returns seconds per stage.

Run by hand: ``python -m pincode.bench.dataset LAKE OUT [CONFIG_JSON]`` prints the JSON of one build.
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


def _main(argv: list[str]) -> None:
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
