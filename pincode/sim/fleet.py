"""One day of fleet operation: demand, dispatch, tasks, charging, parking (discrete events).

Tasks arrive as a Poisson process whose rate follows an hourly demand profile (two shifts, a
lunch dip, a quiet night) scaled by the weekday. A task names a pod (popularity is skewed: a few
pods are wanted often) and is given to the idle robot nearest to it, or to a robot that has just
finished a task (chaining, as real fleets do). A task is planned in two parts, each when it starts:

``fetch`` (drive to the pod) -> lift; then, from under the pod, ``carry`` (to the station whose
queue clears first; the robot waits under the pod while that queue is long; stops in the queue
lane are ``queue`` waypoints) -> ``dwell`` (picking) -> ``return`` (back to the pod) -> drop.
A part that cannot be planned is retried a little later from where the robot waits (a bay or
under its pod, cells nobody else uses).

After a task a robot with a low battery goes to a free charger (``charge``); with nothing to do it
drives to its home bay (``park``) and idles. After ``last_task_h`` no task starts and everyone
goes home, so the fleet is parked at midnight and every day can be simulated on its own.
Each robot's motion is kept as a list of primitives (see :mod:`pincode.sim.planner`).
"""

from __future__ import annotations

import collections
import dataclasses
import heapq
import math

import numpy as np

from pincode.sim.config import SimConfig
from pincode.sim.layout import Layout
from pincode.sim.planner import PRIM_FIELDS, PlanBuilder
from pincode.sim.reservations import PlanFailed, Reservations
from pincode.sim.routing import Router

HOURLY_DEMAND = np.array(
    [
        0.04,
        0.03,
        0.03,
        0.03,
        0.05,
        0.25,
        0.70,
        0.95,
        1.00,
        1.00,
        0.95,
        0.85,
        0.55,
        0.80,
        0.95,
        1.00,
        0.95,
        0.90,
        0.80,
        0.70,
        0.60,
        0.45,
        0.25,
        0.05,
    ]
)
"""Relative task rate per hour of the day (UTC), peak 1."""
WEEKDAY_DEMAND = (1.0, 1.0, 1.0, 1.0, 1.0, 0.75, 0.55)
"""Relative demand Monday..Sunday."""
DAY_S = 86400.0
CHARGE_CUTOFF_S = 23.6 * 3600.0
IDLE_DRAIN_H = 48.0


@dataclasses.dataclass
class RobotDay:
    """The planned motion of one robot over one day."""

    home_cell: int
    home_theta: float
    prims: np.ndarray
    """(n, len(PRIM_FIELDS)) float64 motion primitives, sorted by start time."""


@dataclasses.dataclass
class DayPlan:
    """Everything the planner decided for one day."""

    robots: list[RobotDay]
    waypoints: list[tuple[int, int, int, float, int, float, str, float]]
    """(robot, task_id, waypoint index, time [s], cell, heading [rad], kind, issued [s]): ``issued`` is the
    instant the plan part holding the waypoint was committed (a part that failed was rolled back before
    anything of it was issued, so no issued waypoint is ever withdrawn)."""
    tasks: int
    failed_plans: int


@dataclasses.dataclass
class _Robot:
    index: int
    cell: int
    d: int
    theta: float
    battery: float
    status: str = "idle"
    pod: int = -1
    charger: int = -1
    backoff: float = 2.0
    retry_task: tuple[float, int] | None = None
    deferred: int = 0
    task_id: int = -1
    next_waypoint: int = 0
    prims: list = dataclasses.field(default_factory=list)


def simulate_day_plan(config: SimConfig, layout: Layout, router: Router, day_index: int) -> DayPlan:
    """Plan one day of the whole fleet (deterministic for ``config.seed`` and ``day_index``)."""
    return _Day(config, layout, router, day_index).run()


class _Day:
    def __init__(self, config: SimConfig, layout: Layout, router: Router, day_index: int) -> None:
        self.cfg, self.layout, self.router = config, layout, router
        self.day_index = day_index
        self.rng = np.random.default_rng(np.random.SeedSequence([config.seed, 1, day_index]))
        self.res = Reservations(layout.n_cells)
        m = config.plan_margin
        self.limits = {
            "v": m * config.v_max,
            "a": m * config.a_max,
            "omega": m * config.omega_max,
            "alpha": m * config.alpha_max,
            "loaded": config.loaded_factor,
        }
        self.robots = []
        for r in range(config.robots):
            d = int(layout.home_entry[r])
            self.robots.append(_Robot(r, int(layout.homes[r]), d, d * math.pi / 2, float(self.rng.uniform(0.45, 1.0))))
            self.res.park(int(layout.homes[r]), r, 0.0)
        n_pods = len(layout.pods)
        popularity = 1.0 / np.arange(1, n_pods + 1) ** 0.8
        self.pod_cdf = np.cumsum(self.rng.permutation(popularity / popularity.sum()))
        self.pod_busy = np.zeros(n_pods, dtype=bool)
        self.charger_busy = np.zeros(len(layout.chargers), dtype=bool)
        self.station_free = np.zeros(len(layout.stations))
        self.pending: collections.deque[tuple[float, int]] = collections.deque()
        self.idle: set[int] = set(range(config.robots))
        self.events: list[tuple[float, int, str, int]] = []
        self.seq = 0
        self.waypoints: list[tuple[int, int, int, float, int, float, str, float]] = []
        self.task_counter = 0
        self.failed = 0
        self.tasks = 0
        self.cutoff = config.last_task_h * 3600.0
        self.pods_xy = np.stack([layout.pods % layout.width, layout.pods // layout.width], axis=1)
        self.homes_xy = np.stack([layout.homes % layout.width, layout.homes // layout.width], axis=1)

    # -- events ------------------------------------------------------------------------------
    def push(self, t: float, kind: str, who: int) -> None:
        heapq.heappush(self.events, (t, self.seq, kind, who))
        self.seq += 1

    def run(self) -> DayPlan:
        cfg = self.cfg
        weekday = cfg.day(self.day_index).weekday()
        scale = cfg.peak_tasks_per_robot_h * cfg.robots * WEEKDAY_DEMAND[weekday] * float(self.rng.uniform(0.9, 1.1))
        for hour in range(24):
            n = int(self.rng.poisson(scale * HOURLY_DEMAND[hour]))
            for t in np.sort(self.rng.uniform(hour * 3600.0, (hour + 1) * 3600.0, n)):
                if t < self.cutoff:
                    self.push(float(t), "task", -1)
        while self.events:
            t, _, kind, who = heapq.heappop(self.events)
            if t >= DAY_S:
                break
            self.res.advance(t)
            if kind == "task":
                self.pending.append((t, -1))
                self.dispatch(t)
            elif kind == "carry":
                self.plan(self.robots[who], t, "carry", None)
            else:
                self.free(self.robots[who], t)
        robots = []
        for rb in self.robots:
            prims = np.array(rb.prims, dtype=np.float64).reshape(-1, len(PRIM_FIELDS))
            home = int(self.layout.homes[rb.index])
            robots.append(RobotDay(home, float(self.layout.home_entry[rb.index]) * math.pi / 2, prims))
        return DayPlan(robots, self.waypoints, self.tasks, self.failed)

    def pick_pod(self) -> int:
        for _ in range(20):
            pod = int(np.searchsorted(self.pod_cdf, self.rng.uniform() * self.pod_cdf[-1]))
            pod = min(pod, len(self.pod_cdf) - 1)
            if not self.pod_busy[pod]:
                return pod
        free = np.flatnonzero(~self.pod_busy)
        return int(free[self.rng.integers(len(free))]) if len(free) else 0

    def dispatch(self, t: float) -> None:
        while self.pending and self.idle:
            pod = self.pick_pod() if self.pending[0][1] < 0 else self.pending[0][1]
            self.pending[0] = (self.pending[0][0], pod)
            idle = sorted(self.idle)
            here = np.array(
                [[self.robots[r].cell % self.layout.width, self.robots[r].cell // self.layout.width] for r in idle]
            )
            dist = np.abs(here - self.pods_xy[pod]).sum(axis=1)
            r = idle[int(np.argmin(dist))]
            self.idle.discard(r)
            self.free(self.robots[r], t)
            if self.robots[r].status == "retry":
                break

    # -- decisions ----------------------------------------------------------------------------
    def free(self, rb: _Robot, t: float) -> None:
        home = int(self.layout.homes[rb.index])
        if rb.retry_task is not None:
            self.pending.appendleft(rb.retry_task)
            rb.retry_task = None
        if t >= self.cutoff:
            if rb.cell != home:
                self.plan(rb, t, "park", None)
            else:
                rb.status = "idle"
            return
        free_chargers = np.flatnonzero(~self.charger_busy)
        if rb.battery < self.cfg.battery_low and len(free_chargers) and rb.charger < 0:
            here = np.array([rb.cell % self.layout.width, rb.cell // self.layout.width])
            ch = self.layout.chargers[free_chargers]
            dist = np.abs(np.stack([ch % self.layout.width, ch // self.layout.width], 1) - here).sum(1)
            self.plan(rb, t, "charge", int(free_chargers[int(np.argmin(dist))]))
        elif self.pending:
            self.plan(rb, t, "task", self.pending.popleft())
        elif rb.cell != home:
            self.plan(rb, t, "park", None)
        else:
            rb.status = "idle"
            self.idle.add(rb.index)

    def plan(self, rb: _Robot, t: float, what: str, arg) -> None:
        cfg, layout, router = self.cfg, self.layout, self.router
        b = PlanBuilder(layout, self.res, rb.index, self.rng, self.limits, cfg.settle_s, cfg.wobble_m)
        start_cell = rb.cell
        self.res.unpark(start_cell)
        state = rb.cell * 4 + rb.d
        theta = rb.theta
        try:
            if what == "task":  # fetch: drive to the pod and lift it
                pod = arg[1] if arg[1] >= 0 and not self.pod_busy[arg[1]] else self.pick_pod()
                arg = (arg[0], pod)
                pod_cell = int(layout.pods[pod])
                route = router.route(state, pod_cell)
                t1, theta = b.drive(route, t, theta, False, "fetch")
                b.hold(pod_cell, t1, t1 + cfg.lift_s)
                t_end, end_state, end_cell = t1 + cfg.lift_s, route[-1], pod_cell
            elif what == "carry":  # carry, queue, dwell, return, drop
                pod_cell = rb.cell
                st = int(np.argmin(self.station_free + 1e-3 * np.arange(len(self.station_free))))
                station = int(layout.stations[st])
                route = router.route(state, station)
                start = self.station_free[st] - b.estimate(route, True) - float(self.rng.uniform(0, 10))
                if start > t + 1.0 and rb.deferred < 6:  # that queue is long: wait under the pod
                    rb.deferred += 1
                    self.res.park(start_cell, rb.index, t)
                    self.push(start, "carry", rb.index)
                    return
                # first come, first served: the station is closed to this robot until it is free
                fifo = self.res.commit((station,), (t,), (max(t, self.station_free[st]),), -2)
                try:
                    t2, theta = b.drive(route, t, theta, True, "carry")
                finally:
                    self.res.rollback([fifo])
                b.waypoints[-1] = b.waypoints[-1][:3] + ("dwell",)
                dwell = cfg.dwell_median_s * float(np.exp(0.45 * self.rng.standard_normal()))
                b.hold(station, t2, t2 + dwell)
                t2 += dwell
                back = router.route(route[-1], pod_cell)
                t3, theta = b.drive(back, t2, theta, True, "return")
                b.hold(pod_cell, t3, t3 + cfg.lift_s)
                t_end, end_state, end_cell = t3 + cfg.lift_s, back[-1], pod_cell
                self.station_free[st] = t2 + 6.0
            else:
                target = int(layout.chargers[arg]) if what == "charge" else int(layout.homes[rb.index])
                route = router.route(state, target)
                t_end, theta = b.drive(route, t, theta, False, what)
                end_state, end_cell = route[-1], target
        except PlanFailed:
            b.rollback()
            self.res.park(start_cell, rb.index, t)
            self.failed += 1
            if what == "task":
                rb.retry_task = arg
            self.push(t + rb.backoff, "carry" if what == "carry" else "free", rb.index)
            rb.backoff = min(rb.backoff * 2.0, 30.0)
            rb.status = "retry"
            return
        # success: release what the robot held, commit the plan
        rb.backoff = 2.0
        if what != "carry":
            if rb.pod >= 0:
                self.pod_busy[rb.pod] = False
                rb.pod = -1
            if rb.charger >= 0:
                self.charger_busy[rb.charger] = False
                rb.charger = -1
            rb.task_id = self.day_index * 1_000_000 + self.task_counter
            rb.next_waypoint = 0
            self.task_counter += 1
        for k, (tw, cell, th, kind) in enumerate(b.waypoints):
            self.waypoints.append((rb.index, rb.task_id, rb.next_waypoint + k, tw, cell, th, kind, t))
        rb.next_waypoint += len(b.waypoints)
        rb.prims.extend(b.prims)
        rb.battery -= b.moving_s / (cfg.battery_motion_h * 3600.0) + (t_end - t) / (IDLE_DRAIN_H * 3600.0)
        rb.cell, rb.d, rb.theta = end_cell, end_state % 4, theta
        self.res.park(end_cell, rb.index, t_end)
        rb.status = "busy"
        if what == "task":
            rb.pod = arg[1]
            self.pod_busy[rb.pod] = True
            rb.deferred = 0
            self.push(t_end, "carry", rb.index)
        elif what == "carry":
            self.tasks += 1
            self.push(t_end, "free", rb.index)
        elif what == "charge":
            rb.charger = arg
            self.charger_busy[arg] = True
            charge_s = (1.0 - max(rb.battery, 0.0)) * cfg.charge_full_min * 60.0
            done = max(t_end + 60.0, min(t_end + charge_s, CHARGE_CUTOFF_S))
            rb.battery = min(1.0, max(rb.battery, 0.0) + (done - t_end) / (cfg.charge_full_min * 60.0))
            self.push(done, "free", rb.index)
        else:
            self.push(t_end, "free", rb.index)
