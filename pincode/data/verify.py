"""Check a built dataset against an independent SQL query over the lake's ``poses_1hz`` view.

``sql/window_bruteforce.sql`` recomputes, day by day, every window's eligible robots and their
distances by a range join (no running sums, no per-segment partitions: a different formulation
from ``sql/window_top_n.sql``). :func:`verify_dataset` applies the split rule from the manifest
and compares the windows per split, their starts and every top-N list with ``index.parquet``.
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from pincode.core.sqlfiles import load_sql
from pincode.lake.views import open_lake


@dataclass(frozen=True)
class VerifyResult:
    """Outcome of :func:`verify_dataset`.

    Attributes:
        windows: split -> windows in the dataset.
        expected: split -> windows the independent query finds.
        only_in_dataset, only_in_query: starts found by one side only.
        top_n_mismatches: starts on both sides whose robot lists differ.
    """

    windows: dict[str, int]
    expected: dict[str, int]
    only_in_dataset: int
    only_in_query: int
    top_n_mismatches: int

    @property
    def ok(self) -> bool:
        """True when the query reproduces the dataset exactly."""
        return (
            self.windows == self.expected
            and self.only_in_dataset == 0
            and self.only_in_query == 0
            and self.top_n_mismatches == 0
        )

    def to_dict(self) -> dict:
        """JSON-able dict with ``ok``."""
        return {**asdict(self), "ok": self.ok}


def _epoch_day(day: str) -> int:
    return int(dt.datetime.fromisoformat(day).replace(tzinfo=dt.timezone.utc).timestamp())


def verify_dataset(lake: str | Path, dataset: str | Path) -> VerifyResult:
    """Recompute the windows of ``dataset`` from ``lake``'s ``poses_1hz`` and compare."""
    manifest = json.loads((Path(dataset) / "manifest.json").read_text(encoding="utf-8"))
    w, slide, n = manifest["window_s"], manifest["slide_s"], manifest["top_n"]
    split_of = {d: s for s, meta in manifest["splits"].items() for d in meta["days"]}
    pad, history_s = int(manifest["config"].get("edge_pad_s", 0)), int(manifest.get("history_s") or 0)
    con = open_lake(lake)
    frames = []
    try:
        for day in sorted(split_of):
            start = _epoch_day(day)
            df = con.execute(
                load_sql("window_bruteforce"),
                {"day_start": start, "day_end": start + 86400, "window_s": w, "slide_s": slide},
            ).df()
            end_day = pd.to_datetime(df["start"] + w, unit="s", utc=True).dt.date.astype(str)
            df = df[((end_day == day) | (end_day.map(split_of) == split_of[day])) & (df["n_eligible"] >= n)]
            # the guard band at a midnight between two splits (pincode.data.windows: edge_pad_s, history)
            one = dt.timedelta(days=1)
            here = dt.date.fromisoformat(day)
            if split_of.get((here + one).isoformat(), split_of[day]) != split_of[day]:
                df = df[df["start"] + w < start + 86400 - pad]
            if split_of.get((here - one).isoformat(), split_of[day]) != split_of[day]:
                df = df[df["start"] - history_s >= start + pad]
            frames.append(df.assign(split=split_of[day], top=df["ranked"].map(lambda r: list(r[:n]))))
    finally:
        con.close()
    ref = pd.concat(frames) if frames else pd.DataFrame(columns=["start", "split", "top"])
    index = pd.read_parquet(Path(dataset) / "index.parquet")
    ours = pd.DataFrame(
        {
            "start": index["start_ts"].astype("int64") // 1_000_000,
            "split": index["split"],
            "top": index["robot_ids"].map(list),
        }
    )
    merged = ours.merge(
        ref[["start", "split", "top"]], on=["start", "split"], how="outer", suffixes=("", "_ref"), indicator=True
    )
    both = merged[merged["_merge"] == "both"]
    return VerifyResult(
        windows={k: int(v) for k, v in ours.groupby("split").size().items()},
        expected={k: int(v) for k, v in ref.groupby("split").size().items()},
        only_in_dataset=int((merged["_merge"] == "left_only").sum()),
        only_in_query=int((merged["_merge"] == "right_only").sum()),
        top_n_mismatches=int((both["top"] != both["top_ref"]).sum()),
    )
