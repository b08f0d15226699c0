"""``SimConfig``: every parameter of the warehouse fleet simulator, with units and reasons.

Loaded from the ``[simulate]`` table of a profile (``pincode/profiles/<name>.toml``) by
:func:`pincode.core.config.load_section`; CLI options override single fields. All lengths in metres,
times in seconds, angles in radians.
"""

from __future__ import annotations

import dataclasses
import datetime as dt

from pincode.core.config import require
from pincode.core.errors import ConfigError

FORMATS = ("parquet", "csv")


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Configuration of one simulator run (fleet, layout, dynamics, sensors, logging)."""

    robots: int = 20
    """Fleet size (``--robots``). The layout (blocks, stations, chargers, parking bays) scales with it."""
    days: int = 6
    """Number of whole UTC days to simulate (``--days``); one pose file and one plan file per day."""
    start: str = "2026-01-05"
    """First day, ``YYYY-MM-DD`` (``--start``). 2026-01-05 is a Monday; weekends carry less demand."""
    seed: int = 0
    """Master seed (``--seed``). Same seed and config -> byte-identical files."""
    format: str = "parquet"
    """Pose file format (``--format``): ``parquet`` or ``csv`` (ts as ISO-8601 with ``Z``)."""
    workers: int = 2
    """Processes that simulate days in parallel (days are independent: the fleet is parked at
    midnight). Does not change the output."""

    # --- layout -------------------------------------------------------------------------------
    cell_m: float = 1.2
    """Side of one grid cell (a pod footprint, one lane width)."""
    pods_per_robot: float = 8.0
    """Storage pods per robot; blocks of 2 x 5 pods are added until this many pods exist."""
    robots_per_station: float = 8.0
    """Fleet size per pick station (at least one station)."""
    robots_per_charger: float = 5.0
    """Fleet size per charger (at least one charger)."""
    queue_cells: int = 4
    """Length of each station's queue lane (cells before the station cell)."""

    # --- tasks and fleet behaviour ----------------------------------------------------------------
    peak_tasks_per_robot_h: float = 5.0
    """Task arrival rate at the busiest hour, per robot and hour (the hourly profile scales it)."""
    dwell_median_s: float = 22.0
    """Median pick time at a station (log-normal, sigma 0.45)."""
    lift_s: float = 2.0
    """Time to lift or drop a pod (robot stationary under the pod)."""
    battery_low: float = 0.3
    """Battery fraction under which a robot goes to a free charger after its task."""
    battery_motion_h: float = 3.0
    """Hours of driving that empty a full battery."""
    charge_full_min: float = 45.0
    """Minutes to charge an empty battery to full."""
    last_task_h: float = 23.25
    """Hour of the day after which no task is started; every robot then returns to its home bay,
    so the fleet is parked at midnight and days are independent."""

    # --- dynamics --------------------------------------------------------------------------------
    v_max: float = 1.5
    """Linear speed limit of the drive [m/s]."""
    a_max: float = 1.0
    """Linear acceleration limit [m/s^2]."""
    omega_max: float = 1.5
    """Angular rate limit [rad/s] (in-place rotation)."""
    alpha_max: float = 2.5
    """Angular acceleration limit [rad/s^2]."""
    plan_margin: float = 0.9
    """Planned profiles use this fraction of the limits, so lag and wobble never exceed them."""
    loaded_factor: float = 0.7
    """Speed and acceleration factor while carrying a pod."""
    lag_s: tuple[float, float] = (0.12, 0.25)
    """Range of the per-robot first-order actuator time constant [s]."""
    settle_s: float = 0.8
    """Pause after each straight run before rotating (the controller settles)."""
    wobble_m: float = 0.03
    """Typical lateral tracking excursion on a long straight run [m]."""
    internal_hz: float = 10.0
    """Rate at which true trajectories are generated internally [Hz] (>= 10)."""

    # --- sensors ---------------------------------------------------------------------------------
    odo_scale_sd: float = 0.03
    """Per-robot odometry scale bias (v and omega), standard deviation (fraction)."""
    odo_window_s: float = 0.3
    """Odometry reports the mean velocity over this trailing window [s] (the drive's estimator)."""
    v_noise_sd: float = 0.02
    """Odometry speed noise [m/s] while moving."""
    omega_noise_sd: float = 0.015
    """Odometry angular-rate noise [rad/s] while moving."""
    gyro_bias_sd: float = 0.0015
    """Per-robot constant angular-rate bias [rad/s]."""
    slip_accel: float = 0.04
    """Wheel slip at full acceleration (fraction); slip grows with |a| / a_max."""
    slip_patch_frac: float = 0.03
    """Fraction of floor cells that are slippery (dust, spills)."""
    slip_patch: float = 0.08
    """Extra wheel slip on a slippery cell (fraction)."""
    slip_rotation: float = 0.05
    """Mean wheel slip during in-place rotation (fraction; per robot)."""
    pos_noise_sd: float = 0.015
    """Localisation position noise [m]."""
    theta_noise_sd: float = 0.008
    """Localisation heading noise [rad]."""
    jumps_per_h: float = 0.4
    """Rate of localisation jumps per robot-hour (a wrong fix held for a few seconds)."""
    jump_sd_m: float = 0.15
    """Size of a localisation jump [m] (per axis)."""

    # --- logging ---------------------------------------------------------------------------------
    jitter_sd_s: float = 0.12
    """Standard deviation of the record time jitter around the robot's 1 Hz phase [s] (clipped at +-0.45)."""
    drop_prob: float = 0.01
    """Probability that a record is dropped."""
    outages_per_day: float = 1.0
    """Rate of longer logging outages per robot-day (5 s to 3 min)."""
    duplicate_prob: float = 0.004
    """Probability that a record is written twice."""
    corrupt_prob: float = 2e-4
    """Probability that a record is corrupt (NaN or out-of-range value)."""

    def __post_init__(self) -> None:
        require(
            isinstance(self.robots, int) and self.robots >= 1,
            f"robots (--robots) must be an integer >= 1, got {self.robots!r}",
        )
        require(self.robots <= 2000, f"robots (--robots) must be <= 2000, got {self.robots}")
        require(
            isinstance(self.days, int) and self.days >= 1, f"days (--days) must be an integer >= 1, got {self.days!r}"
        )
        try:
            dt.date.fromisoformat(str(self.start))
        except ValueError:
            raise ConfigError(f"start (--start) must be a date YYYY-MM-DD, got {self.start!r}") from None
        require(
            isinstance(self.seed, int) and self.seed >= 0, f"seed (--seed) must be an integer >= 0, got {self.seed!r}"
        )
        require(self.format in FORMATS, f"format (--format) must be one of {', '.join(FORMATS)}, got {self.format!r}")
        require(
            isinstance(self.workers, int) and self.workers >= 1,
            f"workers must be an integer >= 1, got {self.workers!r}",
        )
        require(0.5 <= self.cell_m <= 3.0, f"cell_m must be in [0.5, 3] m, got {self.cell_m}")
        require(self.pods_per_robot > 0, f"pods_per_robot must be > 0, got {self.pods_per_robot}")
        require(self.robots_per_station > 0, f"robots_per_station must be > 0, got {self.robots_per_station}")
        require(self.robots_per_charger > 0, f"robots_per_charger must be > 0, got {self.robots_per_charger}")
        require(1 <= self.queue_cells <= 20, f"queue_cells must be in [1, 20], got {self.queue_cells}")
        require(
            self.peak_tasks_per_robot_h >= 0, f"peak_tasks_per_robot_h must be >= 0, got {self.peak_tasks_per_robot_h}"
        )
        require(self.dwell_median_s > 0, f"dwell_median_s must be > 0, got {self.dwell_median_s}")
        require(0 <= self.battery_low < 1, f"battery_low must be in [0, 1), got {self.battery_low}")
        require(0 < self.last_task_h <= 23.5, f"last_task_h must be in (0, 23.5], got {self.last_task_h}")
        for name in ("v_max", "a_max", "omega_max", "alpha_max", "battery_motion_h", "charge_full_min"):
            require(getattr(self, name) > 0, f"{name} must be > 0, got {getattr(self, name)}")
        require(0 < self.plan_margin <= 1, f"plan_margin must be in (0, 1], got {self.plan_margin}")
        require(0 < self.loaded_factor <= 1, f"loaded_factor must be in (0, 1], got {self.loaded_factor}")
        require(
            len(self.lag_s) == 2 and 0 < self.lag_s[0] <= self.lag_s[1] <= 0.3,
            "lag_s must be (low, high) with 0 < low <= high <= 0.3 s "
            f"(lag must stay under half a cell), got {self.lag_s}",
        )
        require(
            self.v_max * self.lag_s[1] < 0.5 * self.cell_m,
            "v_max * lag_s[1] must be < cell_m / 2 so a lagging robot stays in its reserved cells, "
            f"got {self.v_max * self.lag_s[1]:.2f} m",
        )
        require(self.internal_hz >= 10, f"internal_hz must be >= 10, got {self.internal_hz}")
        require(0 <= self.wobble_m <= 0.1, f"wobble_m must be in [0, 0.1] m, got {self.wobble_m}")
        require(self.settle_s >= 0, f"settle_s must be >= 0, got {self.settle_s}")
        for name in ("drop_prob", "duplicate_prob", "corrupt_prob", "slip_patch_frac"):
            value = getattr(self, name)
            require(0 <= value < 0.5, f"{name} must be in [0, 0.5), got {value}")
        require(0.1 <= self.odo_window_s <= 1.0, f"odo_window_s must be in [0.1, 1] s, got {self.odo_window_s}")
        require(0 <= self.jitter_sd_s <= 0.3, f"jitter_sd_s must be in [0, 0.3] s, got {self.jitter_sd_s}")

    @property
    def start_date(self) -> dt.date:
        """``start`` as a date."""
        return dt.date.fromisoformat(str(self.start))

    def day(self, index: int) -> dt.date:
        """The date of day ``index`` (0-based)."""
        return self.start_date + dt.timedelta(days=index)
