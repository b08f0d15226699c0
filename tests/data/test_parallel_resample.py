"""``resample_lake`` with worker processes (``DatasetConfig.workers = 2``) against the serial run.

The fixture is four days of five robots in two-robot chunks (one or two a day), with segments
crossing midnight: one whose id must be carried from a segment that began outside the next day's
read window (``a``), one carried over two midnights (``b``), one that ends just before midnight
while the next day starts a new segment (``d``). Pass: partitions byte-identical, sidecars and
summaries equal, the dataset id equal; the chunks ran in the workers, not in the test process.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import multiprocessing
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import DAY0, epoch_s

from pincode.core.angles import wrap_angle
from pincode.core.errors import ConfigError, DataError
from pincode.core.progress import Progress
from pincode.data import day_resampling
from pincode.data.build import build_dataset
from pincode.data.config import DatasetConfig
from pincode.data.resample import resample_lake

DAYS = [DAY0 + dt.timedelta(days=k) for k in range(4)]


def _drive(t0: float, t1: float, step: float, seed: int, speed: float = 1.0, logged: bool = True) -> dict:
    """Records every ``step`` s (jittered) over ``[t0, t1]`` of a robot driving a gentle curve."""
    t = np.arange(t0, t1, step)
    t = t + np.random.default_rng(seed).uniform(-0.2, 0.2, t.shape[0])
    a = 0.01 * (t - t0)
    rec = {"t": t, "x": speed * 50 * np.sin(a), "y": speed * 50 * (1 - np.cos(a)), "theta": wrap_angle(a)}
    if logged:
        rec["v"], rec["omega"] = np.full_like(t, speed * 0.5), np.full_like(t, 0.01)
    return rec


def _join(*parts: dict) -> dict:
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _records() -> dict:
    d = [epoch_s(day) for day in DAYS]
    return {
        "a": _drive(d[1] - 600, d[1] + 600, 1.0, 1),  # 23:50 -> 00:10: carried id
        "b": _drive(d[1] - 3600, d[2] + 3600, 3.0, 2),  # 23:00 -> 01:00 two days on
        "c": _join(
            _drive(d[1] + 3600, d[1] + 3900, 1.0, 3),  # gaps of 30 s and 2 h
            _drive(d[1] + 3930, d[1] + 4300, 1.0, 4),
            _drive(d[1] + 11500, d[1] + 11900, 1.0, 5),
            _drive(d[3] - 30, d[3] + 120, 1.0, 6),
        ),  # starts inside the pad
        "d": _join(
            _drive(d[2] - 900, d[2] - 2, 1.0, 7),  # ends 2 s before midnight,
            _drive(d[2] + 30, d[2] + 700, 1.0, 8),
        ),  # a new segment after it
        "e": _drive(d[3] + 5000, d[3] + 5600, 1.0, 9, logged=False),  # derived controls
    }


def _published(lake) -> dict[str, object]:
    """Every poses_1hz file: Parquet as its SHA-256, sidecars as JSON."""
    out = {}
    for path in sorted((lake / "poses_1hz").rglob("*")):
        if path.is_file():
            key, data = str(path.relative_to(lake)), path.read_bytes()
            out[key] = json.loads(data) if path.suffix == ".json" else hashlib.sha256(data).hexdigest()
    return out


def _summary(s) -> dict:
    return {k: v for k, v in s.to_dict().items() if k != "seconds"}


@pytest.fixture
def chunks_of_two(monkeypatch):
    """Two robots per chunk (the chunks are cut in this process, so the workers get the same ones)."""
    monkeypatch.setattr(day_resampling, "ROBOTS_PER_CHUNK", 2)


def _in_workers_only(monkeypatch):
    """Make resampling a chunk in this process fail: the parallel run must leave it to its workers."""

    def refuse(*args, **kwargs):
        raise AssertionError("a chunk was resampled in the parent process")

    monkeypatch.setattr(day_resampling, "resample_chunk", refuse)


def test_two_workers_publish_the_serial_bytes_and_dataset(raw_lake, chunks_of_two, tmp_path, monkeypatch):
    lake = raw_lake(_records())
    config = dict(window_s=60, slide_s=10, top_n=2, train_fraction=0.5)
    serial = build_dataset(lake, tmp_path / "serial", DatasetConfig(**config))
    expected = _published(lake)
    ids = {day: pq.read_table(lake / "poses_1hz" / f"date={day}" / "part-0.parquet").to_pandas() for day in DAYS}
    last_a = ids[DAYS[0]].query("robot_id == 'a'")["segment_id"].iloc[-1]
    assert set(ids[DAYS[1]].query("robot_id == 'a'")["segment_id"]) == {last_a}  # the fixture carries ...
    assert last_a < epoch_s(DAYS[1]) - 120  # ... from outside the pad
    assert {int(ids[day].query("robot_id == 'b'")["segment_id"].nunique()) for day in DAYS[:3]} == {1}
    assert len({int(ids[day].query("robot_id == 'b'")["segment_id"].iloc[0]) for day in DAYS[:3]}) == 1
    assert ids[DAYS[2]].query("robot_id == 'd'")["segment_id"].iloc[0] > epoch_s(DAYS[2])  # not carried

    shutil.rmtree(lake / "poses_1hz")
    _in_workers_only(monkeypatch)
    progress = Progress("dataset build", enabled=False)
    parallel = build_dataset(lake, tmp_path / "parallel", DatasetConfig(**config, workers=2), progress=progress)
    assert multiprocessing.active_children() == []  # the pool is gone
    assert _published(lake) == expected  # Parquet bytes, sidecars
    summaries = [
        {k: v for k, v in json.loads((info.path / "manifest.json").read_text())["resample"].items() if k != "seconds"}
        for info in (serial, parallel)
    ]
    assert summaries[1] == summaries[0] and summaries[0]["days_written"] == 4
    assert progress.done == progress.total == 4 + 4  # resample days, then windows
    assert parallel.built and serial.built and serial.windows["train"] > 0
    assert parallel.id == serial.id
    for name in ("series.npy", "windows_train.npy", "index.parquet"):
        assert (parallel.path / name).read_bytes() == (serial.path / name).read_bytes(), name

    again = resample_lake(lake, DatasetConfig(workers=2))  # unchanged days skip
    assert (again.days_written, again.days_unchanged) == (0, 4) and _published(lake) == expected


def _rewrite_raw(lake, day, table) -> None:
    pq.write_table(table, lake / "poses" / f"date={day}" / "part-0.parquet")


def test_a_rerun_skips_and_rewrites_the_days_the_serial_run_does(raw_lake, chunks_of_two):
    """The rerun sends day 2 to the workers ahead of its turn (its sidecar names a day-1 output that
    is no longer there), then must drop it: day 1 comes back to the bytes day 2 was made from; day 3
    waits for day 2 and is skipped."""
    steps = {}
    for name, workers in (("serial", 1), ("parallel", 2)):
        lake = raw_lake(_records(), name=name)
        original = pq.read_table(lake / "poses" / f"date={DAYS[0]}" / "part-0.parquet")
        first = resample_lake(lake, DatasetConfig())
        moved = original.to_pandas()
        late = moved["ts"] >= moved["ts"].max() - np.timedelta64(60, "s")  # day 0's last minute
        moved.loc[late, "x"] += 0.5
        _rewrite_raw(lake, DAYS[0], pa.Table.from_pandas(moved, schema=original.schema, preserve_index=False))
        partial = resample_lake(lake, DatasetConfig(start=str(DAYS[0]), end=str(DAYS[1])))
        _rewrite_raw(lake, DAYS[0], original)  # same rows, a new file
        final = resample_lake(lake, DatasetConfig(workers=workers))
        steps[name] = [_summary(s) for s in (first, partial, final)], lake
    (serial, serial_lake), (parallel, parallel_lake) = steps["serial"], steps["parallel"]
    assert [(s["days_written"], s["days_unchanged"]) for s in serial] == [(4, 0), (2, 0), (2, 2)]
    assert parallel[2] == serial[2]

    def without_fingerprints(lake):  # the raw files' times differ between the two lakes
        return {k: ({**v, "fingerprint": None} if isinstance(v, dict) else v) for k, v in _published(lake).items()}

    assert without_fingerprints(parallel_lake) == without_fingerprints(serial_lake)


def test_a_chunk_that_breaks_the_schema_fails_as_in_the_serial_run(raw_lake, chunks_of_two):
    records = _records()
    records["e"]["x"] = records["e"]["x"] + 5e7  # day 3: x beyond the schema's range
    outcomes = {}
    for name, workers in (("serial", 1), ("parallel", 2)):
        lake = raw_lake(records, name=name)
        with pytest.raises(DataError, match=f"poses_1hz date={DAYS[3]}: robots c .. e break the schema") as info:
            resample_lake(lake, DatasetConfig(workers=workers))
        outcomes[name] = str(info.value), sorted(p.name for p in (lake / "poses_1hz").iterdir())
    assert outcomes["parallel"] == outcomes["serial"]
    assert outcomes["serial"][1] == [f"date={day}" for day in DAYS[:3]]  # nothing of day 3, no staging
    assert multiprocessing.active_children() == []


def test_a_daemonic_process_resamples_here_with_a_warning(raw_lake, chunks_of_two, monkeypatch, caplog):
    """A Dask worker is a daemon, which may not start processes: same bytes, serially, and it says so."""
    lake = raw_lake(_records())
    resample_lake(lake, DatasetConfig())
    expected = _published(lake)
    shutil.rmtree(lake / "poses_1hz")
    monkeypatch.setattr(multiprocessing.current_process(), "daemon", True)
    with caplog.at_level("WARNING", logger="pincode.data"):
        summary = resample_lake(lake, DatasetConfig(workers=2))
    assert summary.days_written == 4 and _published(lake) == expected
    assert "workers = 2 ignored: this process is a daemon" in caplog.text


@pytest.mark.parametrize("workers", [0, -2, 1.5, True, "2"])
def test_a_bad_worker_count_is_refused_with_its_name(workers):
    with pytest.raises(ConfigError, match=r"workers must be a whole number of worker processes >= 1 .* got"):
        DatasetConfig(workers=workers)


def test_the_dataset_cli_refuses_a_bad_worker_count(tmp_path, capsys):
    from pincode.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["dataset", "build", "--lake", str(tmp_path / "lake"), "--out", str(tmp_path / "out"), "--workers", "0"])
    assert exit_info.value.code == 2
    message = "[dataset]: workers must be a whole number of worker processes >= 1 (1: no workers), got 0"
    assert message in capsys.readouterr().err
