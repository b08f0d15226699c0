"""``pincode simulate``: write simulated warehouse-fleet pose logs and task plans (docs/simulator.md)."""

from __future__ import annotations

import click

from pincode.cli.json_out import emit, json_option, to_stdout
from pincode.core.config import as_dict, load_section
from pincode.core.progress import Progress


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--profile", default="demo", show_default=True, help="Profile: demo, bench, paper, or a .toml path.")
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=True, dir_okay=True),
    help="Output folder; gets poses/poses_YYYY-MM-DD.* and plans/plans_YYYY-MM-DD.parquet.",
)
@click.option("--robots", type=int, default=None, help="Fleet size (overrides the profile).")
@click.option("--days", type=int, default=None, help="Number of days (overrides the profile).")
@click.option("--start", default=None, help="First day, YYYY-MM-DD (overrides the profile).")
@click.option("--seed", type=int, default=None, help="Master seed (overrides the profile).")
@click.option("--format", "fmt", type=click.Choice(["parquet", "csv"]), default=None, help="Pose file format.")
@click.option("--workers", type=int, default=None, help="Processes simulating days in parallel (output is the same).")
@json_option("the summary")
def command(profile, out_dir, robots, days, start, seed, fmt, workers, json_path) -> None:
    """Simulate a warehouse fleet and write its pose logs (one file per day) and task plans."""
    from pincode.sim import SimConfig, simulate

    config = load_section(
        profile, "simulate", SimConfig, robots=robots, days=days, start=start, seed=seed, format=fmt, workers=workers
    )
    click.echo(
        f"simulate: {config.robots} robots x {config.days} days from {config.start} (seed {config.seed}, "
        f"{config.format}) -> {out_dir}",
        err=True,
    )
    progress = Progress("simulate", config.days, "days", interval_s=0.0)
    summary = simulate(config, out_dir, progress)
    click.echo(
        err=to_stdout(json_path),
        message=f"wrote {summary.rows:,} pose rows and {summary.plan_rows:,} plan waypoints in "
        f"{len(summary.days)} days, "
        f"{summary.seconds:.1f}s ({summary.rows_per_s:,.0f} rows/s) -> {summary.out_dir}",
    )
    if json_path is not None:
        payload = {
            "config": as_dict(config),
            "out_dir": str(summary.out_dir),
            "rows": summary.rows,
            "plan_rows": summary.plan_rows,
            "seconds": summary.seconds,
            "rows_per_s": summary.rows_per_s,
            "days": [d.__dict__ for d in summary.days],
        }
        emit(payload, json_path)
