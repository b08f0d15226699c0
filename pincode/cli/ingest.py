"""``pincode ingest SOURCE --lake LAKE [--month YYYY-MM | --from DATE --to DATE] [--map canonical=Source,...]``.

The pose-log format: docs/input-format.md; the lake: docs/lake.md.

Progress (files, rows, ETA) goes to stderr with one log line per notable file (quarantined,
extra columns, duplicate content); the end summary (days published, rows kept, quarantined by
rule) goes to stdout, and as JSON to ``--json FILE`` (``-``: stdout, the JSON alone).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import logging
import sys
from pathlib import Path

import click

from pincode.cli.json_out import emit, json_option
from pincode.core.errors import PincodeError
from pincode.core.months import month_bounds


@click.command(name="ingest")
@click.argument("source")
@click.option("--lake", default="data/lake", show_default=True, help="Lake root folder.")
@click.option("--month", default=None, help="Only this UTC month, YYYY-MM.")
@click.option("--from", "start", default=None, help="First UTC day, YYYY-MM-DD (inclusive).")
@click.option("--to", "end", default=None, help="Last UTC day, YYYY-MM-DD (inclusive).")
@click.option("--profile", default="demo", show_default=True, help="Profile whose [ingest] table configures the rules.")
@click.option(
    "--workers",
    type=int,
    default=None,
    help="Worker processes landing files and publishing days side by side (profile [ingest] workers, "
    "default 1: none); the lake's bytes do not depend on it.",
)
@click.option(
    "--map",
    "column_map",
    default=None,
    metavar="NAME=COLUMN,...",
    help="Read the pose-log columns from the source's own names, e.g. robot_id=RobotName,ts=Timestamp "
    "(over the profile's [ingest] columns, key by key; names are case-sensitive; docs/input-format.md).",
)
@click.option(
    "--plans",
    "plans",
    default=None,
    metavar="DIR",
    help="Also ingest the optional plans table (waypoints with planned_ts and issued_ts) from this folder or glob: "
    "what known-at-t0 forecasts read (docs/input-format.md). Default: SOURCE's sibling folder 'plans' when it "
    "exists (the simulator's layout OUT/poses, OUT/plans), or SOURCE/plans when SOURCE is the simulator's OUT "
    "itself (its poses are then read from OUT/poses only); 'none' skips it.",
)
@json_option("the summary")
@click.option("--quiet", is_flag=True, help="No progress line; warnings only.")
def command(
    source: str,
    lake: str,
    month: str | None,
    start: str | None,
    end: str | None,
    profile: str,
    workers: int | None,
    column_map: str | None,
    plans: str | None,
    json_path: Path | None,
    quiet: bool,
) -> None:
    """Ingest pose logs (Parquet, CSV, CSV.gz) from SOURCE (folder, file or glob) into the lake.

    The columns, units and bad-row rules: docs/input-format.md.
    """
    from pincode.core.config import load_section
    from pincode.core.progress import Progress
    from pincode.lake.columns import parse_map_option
    from pincode.lake.config import IngestConfig
    from pincode.lake.ingest import ingest
    from pincode.lake.plans import ingest_plans, ingest_sources

    if month and (start or end):
        raise PincodeError("give either --month or --from/--to, not both")
    if month:
        start_d, end_d = month_bounds(month, what="--month")
        start, end = start_d.isoformat(), end_d.isoformat()
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(message)s"))
    logger = logging.getLogger("pincode.lake")
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING if quiet else logging.INFO)
    try:
        columns = parse_map_option(column_map) if column_map else None
    except ValueError as exc:
        raise PincodeError(str(exc)) from exc
    config = load_section(profile, "ingest", IngestConfig, workers=workers, columns=columns)
    progress = Progress("ingest", unit="files+days", enabled=not quiet)
    pose_source, plan_source = ingest_sources(source, plans)
    summary = ingest(pose_source, lake, config, start=start, end=end, progress=progress)
    planned = None
    if plan_source is not None:
        if not plan_source.exists():
            raise PincodeError(f"--plans: {plan_source} does not exist")
        planned = ingest_plans(
            plan_source,
            lake,
            run_id=summary.to_dict().get("run_id"),
            start=dt.date.fromisoformat(start) if start else None,
            end=dt.date.fromisoformat(end) if end else None,
        )
    doc = summary.to_dict()
    if planned is not None:
        doc["plans"] = dataclasses.asdict(planned)
    lines = summary.lines() + ([planned.summary()] if planned is not None else [])
    emit(doc, json_path, "\n".join(lines))
