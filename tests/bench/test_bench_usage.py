"""The pipeline bench's accounting (CPU, I/O, disk) and its cleanup, on real processes and files."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from pincode.bench.pipeline import KEEP, clean_case
from pincode.bench.usage import IO_FIELDS, disk_bytes, folder_sizes, snapshot, stage_usage

MIB = 1 << 20

_CHILD = """
import os, sys, time
with open(sys.argv[1], "wb") as handle:
    handle.write(os.urandom(int(sys.argv[2])))
    handle.flush()
    os.fsync(handle.fileno())
end = time.process_time() + float(sys.argv[3])
while time.process_time() < end:
    pass
"""


def test_stage_usage_counts_a_reaped_childs_cpu_and_writes(tmp_path):
    """Pass: a child that writes 4 MiB (fsynced) and burns 0.3 s of CPU shows at least that in the
    parent's snapshots once it is reaped: ``wchar``, ``write_bytes`` (the block layer) and ``cpu_s``;
    the derived figures follow their definitions."""
    before = snapshot()
    subprocess.run([sys.executable, "-c", _CHILD, str(tmp_path / "out.bin"), str(4 * MIB), "0.3"], check=True)
    after = snapshot()
    usage = stage_usage(before, after, cores=2)
    assert usage["cpu_s"] >= 0.3
    assert usage["wall_s"] >= usage["cpu_s"] / 2
    assert usage["cores_busy"] == pytest.approx(usage["cpu_s"] / usage["wall_s"], rel=1e-2)
    assert usage["off_cpu_s"] == pytest.approx(max(0.0, usage["wall_s"] - usage["cpu_s"] / 2), abs=2e-3)
    if before.io is None:
        pytest.skip("no /proc/self/io here")
    assert set(IO_FIELDS) <= set(usage)
    assert usage["wchar"] >= 4 * MIB
    assert usage["write_bytes"] >= 4 * MIB
    assert len(usage["load_avg_1m"]) == 2 and all(v is None or v >= 0 for v in usage["load_avg_1m"])
    for name in ("io_pressure_some_s", "io_pressure_full_s", "cpu_pressure_some_s", "iowait_s"):
        assert usage[name] is None or 0 <= usage[name] <= usage["wall_s"] * os.cpu_count() + 1, name


def _write(path, size: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(os.urandom(size))


def test_disk_bytes_and_folder_sizes_count_allocated_blocks(tmp_path):
    """Pass: a file of random bytes takes at least its size on disk (blocks: less than 64 KiB more);
    a folder takes its files and its own blocks; folder_sizes names every sub-folder to its depth."""
    _write(tmp_path / "case" / "lake" / "poses" / "part-0.parquet", MIB)
    _write(tmp_path / "case" / "logs" / "poses.parquet", 2 * MIB)
    one = disk_bytes(tmp_path / "case" / "lake" / "poses" / "part-0.parquet")
    assert MIB <= one < MIB + 64 * 1024
    sizes = folder_sizes(tmp_path / "case")
    assert set(sizes) == {".", "lake", "logs", "lake/poses"}
    assert sizes["lake/poses"] >= one and sizes["lake"] >= sizes["lake/poses"]
    assert sizes["."] >= sizes["lake"] + sizes["logs"] >= 3 * MIB
    assert disk_bytes(tmp_path / "missing") == 0


@pytest.mark.parametrize("keep", KEEP)
def test_clean_case_leaves_what_keep_says(tmp_path, keep):
    """Pass: ``none`` removes the case folder, ``logs`` leaves only the logs, ``all`` everything;
    the bytes returned are what is left on disk."""
    root = tmp_path / "pipeline-synthetic-1d-2r"
    for part in ("logs/poses/poses_2026-01-05.parquet", "lake/poses/date=2026-01-05/part-0.parquet", "datasets/x/a"):
        _write(root / part, 64 * 1024)
    left = clean_case(root, keep)
    expected = {"none": None, "logs": ["logs"], "all": ["datasets", "lake", "logs"]}[keep]
    assert (sorted(p.name for p in root.iterdir()) if root.exists() else None) == expected
    assert left == disk_bytes(root)
    assert (left == 0) == (keep == "none")


def test_clean_case_refuses_an_unknown_keep(tmp_path):
    with pytest.raises(ValueError, match="keep must be one of none, logs, all"):
        clean_case(tmp_path, "lake")
