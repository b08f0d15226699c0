"""``pincode forecast``: where will these robots be? From a model, initial poses and controls or waypoints."""

from __future__ import annotations

import time
from pathlib import Path

import click

from pincode.errors import PincodeError


def read_table(path: Path, what: str):
    """A Parquet, CSV or CSV.gz file as a DataFrame (clear error naming the file)."""
    import pandas as pd

    if not path.is_file():
        raise PincodeError(f"--{what}: {path} does not exist")
    name = path.name.lower()
    try:
        if name.endswith(".parquet"):
            return pd.read_parquet(path)
        if name.endswith(".csv") or name.endswith(".csv.gz"):
            return pd.read_csv(path)
    except Exception as exc:  # noqa: BLE001 - any reader failure is the file's fault here
        raise PincodeError(f"--{what}: cannot read {path}: {exc}") from exc
    raise PincodeError(f"--{what}: {path} is not .parquet, .csv or .csv.gz")


def write_table(frame, path: Path) -> None:
    """Write ``frame`` as Parquet or CSV by the suffix, atomically."""
    from pincode.atomic import atomic_path

    name = path.name.lower()
    with atomic_path(path) as tmp:
        if name.endswith(".parquet"):
            frame.to_parquet(tmp, index=False)
        elif name.endswith(".csv") or name.endswith(".csv.gz"):
            frame.to_csv(tmp, index=False, compression="gzip" if name.endswith(".gz") else None)
        else:
            raise PincodeError(f"--out: {path} must end in .parquet, .csv or .csv.gz")


@click.command(name="forecast")
@click.option("--model", "model_uri", required=True, help="models:/pincode-forecaster@champion, models:/NAME/VERSION or a model folder.")
@click.option("--initial", "initial_path", required=True, type=click.Path(path_type=Path),
              help="Initial poses: robot_id, x, y, theta [, ts] (Parquet/CSV).")
@click.option("--controls", "controls_path", type=click.Path(path_type=Path),
              help="Reference controls: robot_id, step (or ts), v, omega at 1 Hz.")
@click.option("--waypoints", "waypoints_path", type=click.Path(path_type=Path),
              help="Plans: robot_id, x, y, theta, ts (planned arrival).")
@click.option("--horizon", "horizon_s", type=int, default=60, show_default=True, help="Seconds to forecast.")
@click.option("--plan-reading", type=click.Choice(["rest", "constant"]), default="rest", show_default=True,
              help="How waypoints become controls: rest to rest (wait, rotate, drive; trapezoidal profiles) "
                   "or constant speed and turn rate per leg.")
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Forecast poses: robot_id, step[, ts], x, y, theta (.parquet/.csv).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path), help="Also draw the floor's forecast as a PNG.")
@click.option("--threads", type=int, default=1, show_default=True,
              help="Torch threads (0: torch's default). On a shared machine more threads than free cores are much slower.")
@click.option("--profile", default="demo", show_default=True, help="Profile naming the tracking server for models:/ URIs.")
def command(model_uri: str, initial_path: Path, controls_path: Path | None, waypoints_path: Path | None,
            horizon_s: int, plan_reading: str, out_path: Path, plot_path: Path | None, threads: int, profile: str) -> None:
    """Forecast every robot of --initial for --horizon seconds from --controls or --waypoints."""
    if (controls_path is None) == (waypoints_path is None):
        raise PincodeError("give exactly one of --controls or --waypoints")
    import torch

    from pincode.forecast.service import REST_TO_REST, Forecaster

    if threads > 0:
        torch.set_num_threads(threads)

    initial = read_table(initial_path, "initial")
    controls = read_table(controls_path, "controls") if controls_path else None
    waypoints = read_table(waypoints_path, "waypoints") if waypoints_path else None
    forecaster = Forecaster.load(model_uri, profile=profile)
    started = time.perf_counter()
    result = forecaster.predict(initial, controls=controls, waypoints=waypoints, horizon_s=horizon_s,
                                plan=REST_TO_REST if plan_reading == "rest" else None)
    seconds = time.perf_counter() - started
    write_table(result, out_path)
    click.echo(f"forecast {initial.shape[0]} robots x {horizon_s} s with {forecaster.source} in {seconds:.3f} s -> {out_path}")
    if plot_path is not None:
        from pincode.forecast.plot import plot_floor

        plot_floor(result, plot_path)
        click.echo(f"plot -> {plot_path}")
