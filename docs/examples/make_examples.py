"""Write the example pose log of docs/input-format.md in its three formats (the same ten records).

``python docs/examples/make_examples.py [FOLDER]`` (default: this folder) writes

- ``poses.csv``: ``ts`` as ISO-8601 text with a ``Z``;
- ``poses.csv.gz``: the same CSV, gzip-compressed, with ``ts`` as epoch seconds;
- ``poses.parquet``: ``ts`` as a Parquet ``timestamp[us, tz=UTC]``.

Two robots, five records each, about 1 Hz with jitter: ``amr-01`` drives east at 0.5 m/s with
odometry; ``amr-02`` turns in place at 0.3 rad/s and has no odometry on its third record (empty
``v`` and ``omega``: derived from the poses when the lake is resampled). Units: metres, radians,
m/s, rad/s, UTC. ``pincode ingest docs/examples/poses.csv --lake /tmp/lake`` ingests any of them
into the same ten rows (``tests/lake/test_units_and_mapping.py`` checks it).
"""

from __future__ import annotations

import csv
import gzip
import io
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

START_S = 1_767_600_000.0
"""2026-01-05T08:00:00Z as epoch seconds."""
OFFSETS_S = (0.0, 1.02, 1.98, 3.01, 4.0)
"""Record times after the start [s]: about 1 Hz, with jitter."""


def records() -> pa.Table:
    """The ten example records (ts as epoch seconds, float64)."""
    rows: dict[str, list] = {"robot_id": [], "ts": [], "x": [], "y": [], "theta": [], "v": [], "omega": []}
    for t in OFFSETS_S:  # amr-01: east at 0.5 m/s
        rows["robot_id"].append("amr-01")
        rows["ts"].append(START_S + t)
        rows["x"].append(round(12.0 + 0.5 * t, 3))
        rows["y"].append(4.5)
        rows["theta"].append(0.0)
        rows["v"].append(0.5)
        rows["omega"].append(0.0)
    for k, t in enumerate(OFFSETS_S):  # amr-02: turning in place at 0.3 rad/s, no odometry on record 3
        rows["robot_id"].append("amr-02")
        rows["ts"].append(START_S + t + 0.25)
        rows["x"].append(30.0)
        rows["y"].append(8.25)
        rows["theta"].append(round(1.5708 + 0.3 * t, 4))
        rows["v"].append(None if k == 2 else 0.0)
        rows["omega"].append(None if k == 2 else 0.3)
    return pa.table(rows)


def _csv_bytes(table: pa.Table) -> bytes:
    """A header line, then one line per record; a null is an empty field."""
    sink = io.StringIO()
    writer = csv.writer(sink, lineterminator="\n")
    writer.writerow(table.column_names)
    for row in table.to_pylist():
        writer.writerow(
            ["" if value is None else f"{value:.15g}" if isinstance(value, float) else value for value in row.values()]
        )
    return sink.getvalue().encode()


def _iso(seconds: pa.ChunkedArray) -> pa.Array:
    micros = [round(s * 1e6) for s in seconds.to_pylist()]
    stamps = pa.array(micros, pa.int64()).cast(pa.timestamp("us", tz="UTC"))
    return pa.array([s.strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z" for s in stamps.to_pylist()])


def write_examples(folder: Path) -> list[Path]:
    """Write ``poses.csv``, ``poses.csv.gz`` and ``poses.parquet`` into ``folder``; returns their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    table = records()
    ts = table.schema.get_field_index("ts")
    iso = table.set_column(ts, "ts", _iso(table["ts"]))
    (folder / "poses.csv").write_bytes(_csv_bytes(iso))
    with gzip.GzipFile(folder / "poses.csv.gz", "wb", mtime=0) as handle:  # mtime 0: the same bytes every run
        handle.write(_csv_bytes(table))
    micros = pa.array([round(s * 1e6) for s in table["ts"].to_pylist()], pa.int64())
    stamped = table.set_column(ts, "ts", micros.cast(pa.timestamp("us", tz="UTC")))
    pq.write_table(stamped, folder / "poses.parquet")
    return [folder / "poses.csv", folder / "poses.csv.gz", folder / "poses.parquet"]


if __name__ == "__main__":
    for path in write_examples(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent):
        print(path)
