"""``simulate``: the whole run, day by day (days in parallel processes), files written atomically."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import datetime as dt
import functools
import time
from pathlib import Path

import numpy as np

from pincode.core.errors import PincodeError
from pincode.core.progress import Progress
from pincode.sim.config import SimConfig
from pincode.sim.dynamics import TrueTrajectory, true_trajectory
from pincode.sim.fleet import DayPlan, simulate_day_plan
from pincode.sim.layout import Layout, build_layout
from pincode.sim.routing import Router, build_router
from pincode.sim.sensors import record_robot_day, robot_params, slippery_cells
from pincode.sim.writer import plan_table, pose_table, robot_names, write_plans, write_poses

DAY_S = 86400


@dataclasses.dataclass(frozen=True)
class DayResult:
    """Counts of one simulated day."""

    date: str
    rows: int
    plan_rows: int
    tasks: int
    replans: int
    seconds: float


@dataclasses.dataclass(frozen=True)
class SimSummary:
    """What :func:`simulate` wrote."""

    out_dir: Path
    days: tuple[DayResult, ...]
    rows: int
    """Pose records written (all days)."""
    plan_rows: int
    """Plan waypoints written (all days)."""
    seconds: float
    """Wall-clock time of the run [s]."""

    @property
    def rows_per_s(self) -> float:
        return self.rows / max(self.seconds, 1e-9)

    def pose_files(self) -> list[Path]:
        return sorted((self.out_dir / "poses").glob("poses_*"))


@functools.lru_cache(maxsize=2)
def _world(
    robots: int,
    cell_m: float,
    pods_per_robot: float,
    robots_per_station: float,
    robots_per_charger: float,
    queue_cells: int,
) -> tuple[Layout, Router]:
    cfg = SimConfig(
        robots=robots,
        cell_m=cell_m,
        pods_per_robot=pods_per_robot,
        robots_per_station=robots_per_station,
        robots_per_charger=robots_per_charger,
        queue_cells=queue_cells,
    )
    layout = build_layout(cfg)
    return layout, build_router(layout)


def world(config: SimConfig) -> tuple[Layout, Router]:
    """The layout and route tables for ``config`` (cached per process)."""
    return _world(
        config.robots,
        config.cell_m,
        config.pods_per_robot,
        config.robots_per_station,
        config.robots_per_charger,
        config.queue_cells,
    )


def true_day(config: SimConfig, day_index: int) -> tuple[Layout, DayPlan, list[TrueTrajectory]]:
    """The plan and every robot's true trajectory (internal rate) for one day: for tests and analysis."""
    layout, router = world(config)
    plan = simulate_day_plan(config, layout, router, day_index)
    return layout, plan, [trajectory_of(config, layout, plan, r) for r in range(config.robots)]


def trajectory_of(config: SimConfig, layout: Layout, plan: DayPlan, robot: int) -> TrueTrajectory:
    """Robot ``robot``'s true trajectory for ``plan`` (internal rate, from its home pose)."""
    rd = plan.robots[robot]
    hx, hy = layout.centre(rd.home_cell)
    dt_s = 1.0 / config.internal_hz
    n = int(round(DAY_S * config.internal_hz)) + 2
    return true_trajectory(rd.prims, (float(hx), float(hy), rd.home_theta), robot_params(config, robot).lag_s, n, dt_s)


def pose_path(out_dir: Path, date: dt.date, fmt: str) -> Path:
    return Path(out_dir) / "poses" / f"poses_{date.isoformat()}.{'parquet' if fmt == 'parquet' else 'csv'}"


def plan_path(out_dir: Path, date: dt.date) -> Path:
    return Path(out_dir) / "plans" / f"plans_{date.isoformat()}.parquet"


def simulate_day(config: SimConfig, day_index: int, out_dir: Path) -> DayResult:
    """Simulate day ``day_index`` and write its pose and plan files."""
    started = time.monotonic()
    layout, router = world(config)
    plan = simulate_day_plan(config, layout, router, day_index)
    slippery = slippery_cells(config, layout)
    date = config.day(day_index)
    day_start_us = int(dt.datetime(date.year, date.month, date.day, tzinfo=dt.timezone.utc).timestamp()) * 1_000_000
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("robot", "t_s", "x", "y", "theta", "v", "omega")}
    for r in range(config.robots):
        traj = trajectory_of(config, layout, plan, r)
        rng = np.random.default_rng(np.random.SeedSequence([config.seed, 4, day_index, r]))
        rec = record_robot_day(traj, robot_params(config, r), config, layout, slippery, rng)
        del traj
        parts["robot"].append(np.full(len(rec["t_s"]), r, dtype=np.int32))
        for key, val in rec.items():
            parts[key].append(val)
    cols = {k: np.concatenate(v) for k, v in parts.items()}
    del parts
    ts_us = day_start_us + np.round(cols.pop("t_s") * 1e6).astype(np.int64)
    names = robot_names(config.robots)
    table = pose_table(cols.pop("robot"), ts_us, cols, names)  # by robot, then time
    write_poses(table, pose_path(out_dir, date, config.format), config.format)
    plans = plan_table(plan.waypoints, names, day_start_us, layout.centre)
    write_plans(plans, plan_path(out_dir, date))
    return DayResult(
        date.isoformat(), table.num_rows, plans.num_rows, plan.tasks, plan.failed_plans, time.monotonic() - started
    )


def check_out_dir(out_dir: str | Path) -> Path:
    """The output folder, created; a path that is a file is a user error."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise PincodeError(f"--out: {out} is a file, expected a folder")
    for sub in ("poses", "plans"):
        if (out / sub).exists() and not (out / sub).is_dir():
            raise PincodeError(f"--out: {out / sub} is a file, expected a folder")
    (out / "poses").mkdir(parents=True, exist_ok=True)
    (out / "plans").mkdir(parents=True, exist_ok=True)
    return out


def simulate(config: SimConfig, out_dir: str | Path, progress: Progress | None = None) -> SimSummary:
    """Simulate ``config.days`` days of ``config.robots`` robots into ``out_dir``.

    Writes ``out_dir/poses/poses_YYYY-MM-DD.parquet`` (or ``.csv``) and
    ``out_dir/plans/plans_YYYY-MM-DD.parquet`` per day; each file appears complete or not at all.
    ``progress``: a :class:`pincode.core.progress.Progress` (``update(1, note)`` per finished day) or None.
    Deterministic: the files depend only on ``config`` (not on ``workers``).
    """
    out = check_out_dir(out_dir)
    started = time.monotonic()
    results: list[DayResult] = []

    def done(res: DayResult) -> None:
        results.append(res)
        if progress is not None:
            progress.update(1, f"{res.date}: {res.rows:,} rows, {res.tasks} tasks, {res.seconds:.1f}s")

    workers = min(config.workers, config.days)
    if workers <= 1:
        for d in range(config.days):
            done(simulate_day(config, d, out))
    else:
        import multiprocessing as mp

        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
            futures = [pool.submit(simulate_day, config, d, out) for d in range(config.days)]
            for fut in cf.as_completed(futures):
                done(fut.result())
    results.sort(key=lambda r: r.date)
    return SimSummary(
        out, tuple(results), sum(r.rows for r in results), sum(r.plan_rows for r in results), time.monotonic() - started
    )
