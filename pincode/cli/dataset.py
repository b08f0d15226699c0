"""``pincode dataset build``: resample the lake to 1 Hz, select windows, split, write a dataset;
``pincode dataset resample``: the 1 Hz step alone; ``pincode dataset verify``."""

from __future__ import annotations

from pathlib import Path

import click

from pincode.cli.json_out import emit, json_option
from pincode.core.config import load_section
from pincode.core.progress import Progress

_LAKE = click.option(
    "--lake",
    "lake",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Lake root (holds poses/date=*/ from `pincode ingest`).",
)
_PROFILE = click.option(
    "--profile", default="demo", show_default=True, help="Profile name (demo, bench, paper) or a .toml path."
)
_MAX_GAP = click.option(
    "--max-gap", "max_gap_s", type=float, default=None, help="Longest raw gap a spline bridges [s] (default 5)."
)
_JSON = json_option("the summary")
_QUIET = click.option("--quiet", is_flag=True, help="No progress lines.")


def _workers_option(what: str):
    return click.option(
        "--workers",
        type=int,
        default=None,
        help=f"Worker processes resampling robot chunks (profile [dataset] workers, default 1: none); {what}.",
    )


def _report(doc: dict, text: str, json_path: Path | None) -> None:
    """``text`` on stdout, and ``doc`` as JSON in ``json_path``; with ``json_path`` ``-``, the JSON alone on stdout."""
    emit(doc, json_path, text, indent=1)


@click.group("dataset")
def command() -> None:
    """Build training datasets (1 Hz resampling, windows, split), or resample alone."""


@command.command("build")
@_LAKE
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Datasets root; the dataset goes to OUT/<id>.",
)
@_PROFILE
@click.option("--top-n", type=int, default=None, help="Robots per window (profile default: 10).")
@click.option("--window", "window_s", type=int, default=None, help="Window length [s] (profile default: 240).")
@click.option("--slide", "slide_s", type=int, default=None, help="Seconds between window starts (default: 10).")
@_MAX_GAP
@click.option("--start", default=None, help="First day YYYY-MM-DD to use (inclusive).")
@click.option("--end", default=None, help="Last day YYYY-MM-DD to use (inclusive).")
@click.option("--train-fraction", type=float, default=None, help="Share of the non-test days that train (default 0.8).")
@click.option(
    "--test-fraction",
    type=float,
    default=None,
    help="Share of the days held out as test, the last ones (profile default; 0: no test split).",
)
@_workers_option("the partitions and the dataset id do not depend on it")
@_JSON
@_QUIET
def build(
    lake: Path,
    out: Path,
    profile: str,
    top_n: int | None,
    window_s: int | None,
    slide_s: int | None,
    max_gap_s: float | None,
    start: str | None,
    end: str | None,
    train_fraction: float | None,
    test_fraction: float | None,
    workers: int | None,
    json_path: Path | None,
    quiet: bool,
) -> None:
    """Build the dataset of LAKE under OUT (a no-op when that dataset id already exists)."""
    from pincode.data.build import build_dataset
    from pincode.data.config import DatasetConfig

    config = load_section(
        profile,
        "dataset",
        DatasetConfig,
        top_n=top_n,
        window_s=window_s,
        slide_s=slide_s,
        max_gap_s=max_gap_s,
        start=start,
        end=end,
        train_fraction=train_fraction,
        test_fraction=test_fraction,
        workers=workers,
    )
    progress = Progress("dataset build", unit="day steps (resample, then windows)", enabled=not quiet)
    info = build_dataset(lake, out, config, progress=progress)
    progress.close()
    _report(info.to_dict(), info.summary(), json_path)


@command.command("resample")
@_LAKE
@_PROFILE
@_MAX_GAP
@click.option("--start", default=None, help="First day YYYY-MM-DD to resample (inclusive).")
@click.option("--end", default=None, help="Last day YYYY-MM-DD to resample (inclusive).")
@_workers_option("the partitions do not depend on it")
@_JSON
@_QUIET
def resample(
    lake: Path,
    profile: str,
    max_gap_s: float | None,
    start: str | None,
    end: str | None,
    workers: int | None,
    json_path: Path | None,
    quiet: bool,
) -> None:
    """Resample LAKE's raw poses to 1 Hz (LAKE/poses_1hz) without building a dataset.

    What `pincode forecast --lake` and SQL over `poses_1hz` read; `dataset build` runs the same step
    first (unchanged days are skipped either way), but needs days enough to split.
    """
    from pincode.data.config import DatasetConfig
    from pincode.data.resample import resample_lake

    config = load_section(profile, "dataset", DatasetConfig, max_gap_s=max_gap_s, start=start, end=end, workers=workers)
    progress = Progress("resample", unit="days", enabled=not quiet)
    summary = resample_lake(lake, config, progress=progress)
    progress.close()
    skipped = ", ".join(f"{k} {v}" for k, v in summary.skipped.items() if v) or "none"
    text = (
        f"resampled {lake}/poses_1hz: {summary.days_written} day(s) written, {summary.days_unchanged} unchanged; "
        f"{summary.robots} robots, {summary.input_rows:,} raw records -> {summary.output_rows:,} samples at 1 Hz "
        f"in {summary.segments:,} segments; skipped: {skipped}; {summary.seconds:.1f} s"
    )
    _report(summary.to_dict(), text, json_path)


@command.command("verify")
@click.option("--lake", "lake", type=click.Path(file_okay=False, path_type=Path), required=True, help="Lake root.")
@click.option(
    "--dataset",
    "dataset",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="A dataset folder OUT/<id> built from that lake.",
)
@json_option("the result")
def verify(lake: Path, dataset: Path, json_path: Path | None) -> None:
    """Recompute the windows of DATASET with an independent SQL query over LAKE's poses_1hz."""
    from pincode.core.errors import DataError
    from pincode.data.verify import verify_dataset

    result = verify_dataset(lake, dataset)
    text = (
        f"windows per split: dataset {result.windows}, independent query {result.expected}; "
        f"only in dataset {result.only_in_dataset}, only in query {result.only_in_query}, "
        f"top-N mismatches {result.top_n_mismatches}"
    )
    emit(result.to_dict(), json_path, text, indent=1)
    if not result.ok:
        raise DataError(f"dataset {dataset} is not reproduced by an independent query over {lake}/poses_1hz")
