"""``pincode forecast``: where will these robots be? From a model, initial poses and controls or waypoints."""

from __future__ import annotations

import time
from pathlib import Path

import click

from pincode.core.errors import PincodeError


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
    from pincode.core.atomic import atomic_path

    name = path.name.lower()
    with atomic_path(path) as tmp:
        if name.endswith(".parquet"):
            frame.to_parquet(tmp, index=False)
        elif name.endswith(".csv") or name.endswith(".csv.gz"):
            frame.to_csv(tmp, index=False, compression="gzip" if name.endswith(".gz") else None)
        else:
            raise PincodeError(f"--out: {path} must end in .parquet, .csv or .csv.gz")


def _robot_list(values: tuple[str, ...]) -> list[str] | None:
    """``--robots a,b --robots c`` -> ``["a", "b", "c"]`` (None when not given)."""
    robots = [r.strip() for value in values for r in value.split(",") if r.strip()]
    return robots or None


@click.command(name="forecast")
@click.option(
    "--model",
    "model_uri",
    required=True,
    help="models:/pincode-forecaster@champion, models:/NAME/VERSION or a model folder.",
)
@click.option(
    "--initial",
    "initial_path",
    type=click.Path(path_type=Path),
    help="Initial poses: robot_id, x, y, theta [, ts, v, omega] (Parquet/CSV); records within "
    "--start-tolerance of the start are brought to it on their odometry.",
)
@click.option(
    "--lake",
    "lake_path",
    type=click.Path(path_type=Path),
    help="Read the initial poses (and, without --controls/--waypoints, the logged controls) from this lake at --at.",
)
@click.option(
    "--at",
    "at",
    help="Forecast start, UTC (2026-01-05T08:00:00Z or epoch seconds). Required with --lake; "
    "with --initial the common start (default: the newest record's ts).",
)
@click.option(
    "--robots",
    "robots",
    multiple=True,
    help="With --lake: the robots to forecast (comma-separated, repeatable; "
    "default: every robot with a record near --at).",
)
@click.option(
    "--controls",
    "controls_path",
    type=click.Path(path_type=Path),
    help="Reference controls: robot_id, step (or ts), v, omega at 1 Hz.",
)
@click.option(
    "--waypoints",
    "waypoints_path",
    type=click.Path(path_type=Path),
    help="Plans: robot_id, x, y, theta, ts (planned arrival).",
)
@click.option(
    "--history",
    "history_path",
    type=click.Path(path_type=Path),
    help="With --initial, for a model that reads the robots' past ([model] history_s): robot_id, step "
    "(negative seconds) or ts, x, y, theta, v, omega. --lake reads it from the lake.",
)
@click.option("--horizon", "horizon_s", type=int, default=60, show_default=True, help="Seconds to forecast.")
@click.option(
    "--start-tolerance",
    "start_tolerance_s",
    type=float,
    default=1.0,
    show_default=True,
    help="Largest distance [s] of a robot's start record from the start.",
)
@click.option(
    "--backtest/--no-backtest",
    "backtest",
    default=None,
    help="With --lake: score the forecast against the poses the lake logged (default: whenever it holds "
    "the horizon; always when the controls are the logged ones).",
)
@click.option(
    "--inputs",
    "inputs",
    type=click.Choice(["known", "logged"]),
    default="known",
    show_default=True,
    help="With --lake and neither --controls nor --waypoints: known = a live forecast from what was known at --at "
    "(each robot's newest record at or before it, its causal history, the lake's plans issued by then); logged = "
    "a back-test of the paper's protocol on the controls the lake logged after --at (hindsight only).",
)
@click.option(
    "--plan-reading",
    type=click.Choice(["rest", "constant"]),
    default="rest",
    show_default=True,
    help="How waypoints become controls: rest to rest (wait, rotate, drive; trapezoidal profiles) "
    "or constant speed and turn rate per leg.",
)
@click.option(
    "--out",
    "out_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Forecast poses: robot_id, step[, ts], x, y, theta (.parquet/.csv).",
)
@click.option(
    "--plot",
    "plot_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also draw the floor's forecast as a PNG.",
)
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE",
    help="With --lake: also write the start, the floor and the back-test scores as JSON to FILE ('-' for stdout, "
    "after the printed lines).",
)
@click.option(
    "--threads",
    type=int,
    default=1,
    show_default=True,
    help="Torch threads (0: torch's default). On a shared machine more threads than free cores are much slower.",
)
@click.option(
    "--profile", default="demo", show_default=True, help="Profile naming the tracking server for models:/ URIs."
)
def command(
    model_uri: str,
    initial_path: Path | None,
    lake_path: Path | None,
    at: str | None,
    robots: tuple[str, ...],
    controls_path: Path | None,
    waypoints_path: Path | None,
    history_path: Path | None,
    horizon_s: int,
    start_tolerance_s: float,
    backtest: bool | None,
    inputs: str,
    plan_reading: str,
    out_path: Path,
    plot_path: Path | None,
    json_path: Path | None,
    threads: int,
    profile: str,
) -> None:
    """Forecast every robot of --initial (or of --lake at --at) for --horizon seconds.

    From files: --initial with exactly one of --controls or --waypoints. From the lake: --lake and
    --at (a time, or `latest` for the lake's newest record); without --controls/--waypoints the
    forecast reads only what was known at --at (--inputs known: the newest records, the plans issued
    by then, and says how much of each robot's horizon a plan covers), or, with --inputs logged, the
    controls the lake logged after --at (the paper's protocol). Where the lake holds the horizon the
    forecast is scored against the poses it logged (a back-test), beside the unicycle on the same inputs.
    """
    if (initial_path is None) == (lake_path is None):
        raise PincodeError("give exactly one of --initial (a file of start poses) or --lake with --at")
    if lake_path is None:
        if (controls_path is None) == (waypoints_path is None):
            raise PincodeError("give exactly one of --controls or --waypoints")
        for name, value in (("--robots", robots), ("--backtest", backtest), ("--json", json_path)):
            if value:
                raise PincodeError(f"{name} goes with --lake")
    elif history_path is not None:
        raise PincodeError("--history goes with --initial (from the lake, the robots' history is read from it)")
    else:
        if at is None:
            raise PincodeError("--lake needs --at TIMESTAMP (the forecast start, UTC)")
        if controls_path is not None and waypoints_path is not None:
            raise PincodeError("give at most one of --controls or --waypoints (neither: the controls the lake logged)")
    import torch

    from pincode.forecast.service import REST_TO_REST, Forecaster, prepare_request
    from pincode.settings import Settings

    if threads > 0:
        torch.set_num_threads(threads)
    plan = REST_TO_REST if plan_reading == "rest" else None
    controls = read_table(controls_path, "controls") if controls_path else None
    waypoints = read_table(waypoints_path, "waypoints") if waypoints_path else None
    forecaster = Forecaster.load(model_uri, Settings.load(profile).tracking)
    truth = None
    if lake_path is None:
        assert initial_path is not None  # exactly one of --initial and --lake, checked above
        initial = read_table(initial_path, "initial")
        history = read_table(history_path, "history") if history_path else None
        request = prepare_request(
            initial,
            controls=controls,
            waypoints=waypoints,
            horizon_s=horizon_s,
            plan=plan,
            start=at,
            start_tolerance_s=start_tolerance_s,
            history=history,
            history_s=forecaster.history_s,
        )
        if request.alignment.moved_on.tolist().count("record") < len(request.robot_ids):
            click.echo(request.alignment.summary(), err=True)
        started = time.perf_counter()
        result = forecaster.predict_request(request)
        seconds = time.perf_counter() - started
    else:
        from pincode.forecast.from_lake import forecast_from_lake

        answer = forecast_from_lake(
            forecaster,
            lake_path,
            at,
            horizon_s=horizon_s,
            robots=_robot_list(robots),
            start_tolerance_s=start_tolerance_s,
            controls=controls,
            waypoints=waypoints,
            plan=plan,
            backtest=backtest,
            report=lambda line: click.echo(line, err=True),
            inputs=inputs,
        )
        request, result, seconds, truth = answer.request, answer.forecast, answer.model_seconds, answer.logged
        for note in answer.notes:
            click.echo(f"note: {note}", err=True)
    write_table(result, out_path)
    click.echo(
        f"forecast {len(request.robot_ids)} robots x {horizon_s} s with {forecaster.source} "
        f"in {seconds:.3f} s -> {out_path}"
    )
    if lake_path is not None:
        if answer.plan_coverage is not None:
            click.echo(coverage_line(answer.plan_coverage, horizon_s))
        if answer.plan_situation is not None:
            click.echo(situation_line(answer.plan_situation, horizon_s))
        if answer.backtest is not None:
            click.echo(
                f"back-test against what {lake_path} logged ({answer.backtest.robots} robots, "
                f"{answer.controls_from} controls):"
            )
            for line in answer.backtest.lines():
                click.echo("  " + line)
        if json_path is not None:
            _write_json(json_path, answer, lake_path, horizon_s, forecaster.source)
            if str(json_path) != "-":
                click.echo(f"json -> {json_path}")
    if plot_path is not None:
        from pincode.forecast.plot import plot_floor

        plot_floor(result, plot_path, logged=truth)
        click.echo(f"plot -> {plot_path}")


def _write_json(path: Path, answer, lake: Path, horizon_s: int, model: str) -> None:
    import json

    from pincode.cli.json_out import write_json_text
    from pincode.forecast.start import format_ts

    doc = {
        "lake": str(lake),
        "at": format_ts(answer.floor.at),
        "model": model,
        "horizon_s": horizon_s,
        "robots": [str(r) for r in answer.request.robot_ids],
        "controls": answer.controls_from,
        "plan_coverage": answer.plan_coverage,
        "plan_situation": answer.plan_situation,
        "model_seconds": answer.model_seconds,
        "notes": answer.notes,
        "backtest": answer.backtest.to_json() if answer.backtest is not None else None,
    }
    write_json_text(json.dumps(doc, indent=1), path)


SITUATION_WORDS = {
    "covers_under_way": "a known plan covers it, under way",
    "covers_standing": "a known plan covers it, standing",
    "ends": "their known plan ends within it",
    "none": "no known plan ahead",
}
"""How the operator's line names each plan situation (:data:`pincode.eval.plan_situation.PLAN_SITUATIONS`)."""


COVERAGE_SHOWN = 12
"""Robots the operator's coverage line names (the rest are in ``--json``)."""


def coverage_line(coverage: dict[str, float], horizon_s: int, shown: int = COVERAGE_SHOWN) -> str:
    """One line: each robot's share of the horizon a known plan covers (``coverage``: robot -> [0, 1]), the
    best covered first (then by id), so the robots with a plan ahead are the ones named."""
    ranked = sorted(coverage.items(), key=lambda rc: (-rc[1], rc[0]))
    cells = ", ".join(f"{r} {100 * c:.0f} %" for r, c in ranked[:shown])
    more = f", ... ({len(ranked) - shown} more in --json)" if len(ranked) > shown else ""
    return f"plan coverage of the {horizon_s} s horizon: {cells}{more}"


def situation_line(situations: dict[str, str], horizon_s: int) -> str:
    """One line: how many robots are in each plan situation over the horizon, and what it means for trust."""
    counts = {k: sum(1 for v in situations.values() if v == k) for k in SITUATION_WORDS}
    parts = [f"{n} {SITUATION_WORDS[k]}" for k, n in counts.items() if n]
    return (
        f"plan situation over the {horizon_s} s: "
        + "; ".join(parts)
        + " (a robot whose plan ends, or that has none, may start a move nobody announced: there every model's "
        "error is largest, docs/results.md; per robot in --json)"
    )
