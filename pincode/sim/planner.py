"""Turning a route into timed motion that respects the reservation table.

A route (list of ``(cell, heading)`` states) becomes straight *runs* and in-place *rotations*.
Each run is a trapezoidal profile from rest to rest. While a robot drives from cell ``c[k-1]``
to ``c[k+1]`` it reserves ``c[k]``: cell ``c[k]`` is held from the instant the reference passes
the centre of ``c[k-1]`` until it passes the centre of ``c[k+1]`` (and until the robot leaves, if
it stops there). A robot whose true position lags the reference by less than half a cell is
therefore always inside cells it holds, so two robots are never in one cell at once.

When a run would enter a cell that another robot holds, the robot first tries to follow more
slowly (``SLOW_SPEEDS``); else, if it is in a bay or under a pod, it waits there until the cell is
free; else it stops at the last free cell before the conflict, keeping that cell until the way is
free (or waits where it is): queues form behind stopped robots, and robots yield at intersections
to those that reserved first. Before stopping to turn into a lane it checks that the first cells
of the next run will be free (merging). A plan that cannot be completed raises
:class:`~pincode.sim.reservations.PlanFailed`; the caller rolls it back and retries later.
"""

from __future__ import annotations

import math

import numpy as np

from pincode.sim.layout import BAY, POD, QUEUE, STEP, Layout
from pincode.sim.motion import passage_times, trapezoid
from pincode.sim.reservations import PlanFailed, Reservations

PRIM_FIELDS = ("t0", "T", "x0", "y0", "th0", "ux", "uy", "sth", "D", "vp", "acc", "ta", "wob")
"""Columns of a motion primitive: start [s], duration [s], start pose, unit direction of travel
(runs), rotation sign (rotations), profile length D [m or rad], peak rate, acceleration, ramp
time, lateral wobble amplitude [m]."""

WAIT_S = 1.0
"""Granularity of waiting for a blocked cell [s]."""
ROT_SETTLE_S = 0.4
"""Pause after an in-place rotation before driving."""
MAX_ITER = 400
"""Attempts per straight run before the plan is given up."""
LOOKAHEAD_CELLS = 3
"""Cells of the next run that must be free before a robot stops to turn into it."""
MAX_WAIT_S = 90.0
"""Longest single wait before the way ahead is checked again [s]."""
SLOW_SPEEDS = (0.6, 0.35)
"""Cruise fractions tried, before stopping, to follow a slower robot ahead."""
PRIVATE = (POD, BAY)
"""Cell kinds only one robot ever uses: waiting there never blocks anyone."""

Lookahead = tuple[list[int], list[float], list[float]]
"""``(cells, from, to)``: cells that must be free, each from/until seconds after a stop."""


class PlanBuilder:
    """Accumulates one robot's committed motion for one task; ``rollback`` undoes it all."""

    def __init__(
        self,
        layout: Layout,
        res: Reservations,
        me: int,
        rng: np.random.Generator,
        limits: dict[str, float],
        settle_s: float,
        wobble_m: float,
    ) -> None:
        self.layout, self.res, self.me, self.rng = layout, res, me, rng
        self.limits, self.settle_s, self.wobble_m = limits, settle_s, wobble_m
        self.prims: list[tuple[float, ...]] = []
        self.waypoints: list[tuple[float, int, float, str]] = []  # (t, cell, theta, kind)
        self.tokens: list[list] = []
        self.moving_s = 0.0

    # -- reservations ---------------------------------------------------------------------
    def hold(self, cell: int, t0: float, t1: float) -> None:
        """Hold ``cell`` over ``[t0, t1]`` or raise PlanFailed."""
        cells, t_in, t_out = (cell,), (t0,), (t1,)
        if self.res.first_conflict(cells, t_in, t_out, self.me)[0] >= 0:
            raise PlanFailed("hold")
        self.tokens.append(self.res.commit(cells, t_in, t_out, self.me))

    def rollback(self) -> None:
        self.res.rollback(self.tokens)
        self.tokens.clear()

    # -- motion -----------------------------------------------------------------------------
    def drive(self, states: list[int], t: float, theta: float, loaded: bool, kind: str) -> tuple[float, float]:
        """Follow route ``states`` from rest at time ``t`` with unwrapped heading ``theta``.

        Returns ``(arrival time, heading)``; appends primitives and waypoints of kind ``kind``.
        """
        factor = self.limits["loaded"] if loaded else 1.0
        ops: list[tuple] = []  # ("run", cells, heading) | ("rot", cell, d0, d1)
        cell, d = divmod(states[0], 4)
        run = [cell]
        for s in states[1:]:
            c, nd = divmod(s, 4)
            if c == cell:
                if len(run) > 1:
                    ops.append(("run", run, d))
                    run = [c]
                ops.append(("rot", c, d, nd))
            else:
                run.append(c)
            cell, d = c, nd
        if len(run) > 1:
            ops.append(("run", run, d))
        v, a = self.limits["v"] * factor, self.limits["a"] * factor
        leave = trapezoid(self.layout.cell_m, v, a)[0]
        for i, op in enumerate(ops):
            if op[0] == "run":
                nxt = ops[i + 1] if i + 1 < len(ops) else None
                extra, ahead = 0.0, None
                if nxt is not None:  # the stop cell must stay ours until we have rotated and left it
                    turn = self._rotation_time(nxt[2], nxt[3], factor) + ROT_SETTLE_S
                    extra = turn + leave
                    after = ops[i + 2] if i + 2 < len(ops) else None
                    if after is not None and after[0] == "run":  # and the next run must be possible then
                        ahead = self._dry_run(after[1], turn, factor)
                t = self._run(op[1], op[2], t, theta, factor, kind, extra, ahead)
            else:
                t, theta = self._rotate(op[1], op[2], op[3], t, theta, factor)
        return t, theta

    def estimate(self, states: list[int], loaded: bool) -> float:
        """Free-flow duration [s] of route ``states`` (no waiting), for timing decisions."""
        factor = self.limits["loaded"] if loaded else 1.0
        v, a = self.limits["v"] * factor, self.limits["a"] * factor
        total, run, prev = 0.0, 0, states[0]
        for s in states[1:]:
            if s // 4 == prev // 4:
                if run:
                    total += trapezoid(run * self.layout.cell_m, v, a)[0] + self.settle_s
                    run = 0
                total += self._rotation_time(prev % 4, s % 4, factor) + ROT_SETTLE_S
            else:
                run += 1
            prev = s
        if run:
            total += trapezoid(run * self.layout.cell_m, v, a)[0] + self.settle_s
        return total

    def _dry_run(self, cells: list[int], delay: float, factor: float) -> Lookahead:
        """Cells and hold intervals (relative to the stop) of driving ``cells`` at full speed
        ``delay`` seconds after a stop: what must be free for the robot to go on without waiting."""
        L = self.layout.cell_m
        cells = cells[: LOOKAHEAD_CELLS + 1]
        tp = passage_times(len(cells) - 1, L, self.limits["v"] * factor, self.limits["a"] * factor)
        t_in = [delay] + [delay + x for x in tp[:-1]]
        t_out = [delay + x for x in tp[1:]] + [delay + tp[-1] + self.settle_s]
        return cells[1:], t_in[1:], t_out[1:]

    def _rotation_time(self, d0: int, d1: int, factor: float) -> float:
        delta = (math.pi / 2, math.pi, math.pi / 2)[((d1 - d0) % 4) - 1]
        return trapezoid(delta, self.limits["omega"] * factor, self.limits["alpha"] * factor)[0]

    def _rotate(self, cell: int, d0: int, d1: int, t: float, theta: float, factor: float) -> tuple[float, float]:
        turn = (d1 - d0) % 4
        delta = {1: math.pi / 2, 2: math.pi, 3: -math.pi / 2}[turn]
        w, al = self.limits["omega"] * factor, self.limits["alpha"] * factor
        total, ta, wp = trapezoid(abs(delta), w, al)
        self.hold(cell, t, t + total + ROT_SETTLE_S)
        x, y = self._centre(cell)
        self.prims.append((t, total, x, y, theta, 0.0, 0.0, math.copysign(1.0, delta), abs(delta), wp, al, ta, 0.0))
        self.moving_s += total
        return t + total + ROT_SETTLE_S, theta + delta

    def _run(
        self,
        cells: list[int],
        d: int,
        t: float,
        theta: float,
        factor: float,
        kind: str,
        extra: float,
        ahead: Lookahead | None = None,
    ) -> float:
        """Drive straight along ``cells``; the last cell is also held ``extra`` seconds (the next
        rotation), and ``ahead = (cells, from, to)`` (seconds after the stop, settle included) must
        be free then, else the robot stops short or waits where it is."""
        L = self.layout.cell_m
        v, a = self.limits["v"] * factor, self.limits["a"] * factor
        leave = trapezoid(L, v, a)[0]
        leave2 = trapezoid(2 * L, v, a)[0] + self.settle_s  # holding a cell when starting from rest
        n = len(cells) - 1
        pos = 0
        kinds = self.layout.kind
        res, me = self.res, self.me

        def attempt(end: int, speed: float, hold_after: float, look: Lookahead | None, until: float = 0.0):
            m = end - pos
            tp = passage_times(m, L, v * speed, a)
            t_in = [t] + [t + x for x in tp[:-1]]
            t_out = [t + x for x in tp[1:]]
            stop = t + tp[-1] + self.settle_s
            t_out.append(max(stop + hold_after, until))
            seg = cells[pos : end + 1]
            if look is not None:
                k = len(seg)
                first, _ = res.first_conflict(
                    seg + look[0], t_in + [stop + x for x in look[1]], t_out + [stop + x for x in look[2]], me
                )
            else:
                first, _ = res.first_conflict(seg, t_in, t_out, me)
            if first < 0:
                res_token = res.commit(seg, t_in, t_out, me)
                self.tokens.append(res_token)
                self._add_run(cells[pos], d, m * L, v * speed, a, t, theta)
                stop_kind = "queue" if (end < n and kinds[cells[end]] == QUEUE) else kind
                self.waypoints.append((t + tp[-1], cells[end], theta, stop_kind))
                return -1, stop, 0.0
            if first > m:  # the way on after the stop is blocked
                assert look is not None  # without a look-ahead the segment has m + 1 cells: first <= m
                j = first - k
                enter, need, cell = stop + look[1][j], look[2][j] - look[1][j], look[0][j]
                first = m
            else:
                enter, need, cell = t_in[first], max(t_out[first] - t_in[first], leave2), seg[first]
            return first, res.free_after(cell, enter, need, me), enter

        for _ in range(MAX_ITER):
            if pos >= n:
                return t
            first, free_at, t_enter = attempt(n, 1.0, extra, ahead)
            if first < 0:
                t, pos = free_at, n
                continue
            if first == 0:
                raise PlanFailed("own cell taken (full run)")
            if first >= 2:  # follow a slower robot ahead
                for speed in SLOW_SPEEDS:
                    f2, stop, _ = attempt(n, speed, extra, ahead)
                    if f2 < 0:
                        break
                if f2 < 0:
                    t, pos = stop, n
                    continue
            wait = min(max(WAIT_S, free_at - t_enter + 0.1), MAX_WAIT_S)
            if kinds[cells[pos]] in PRIVATE:  # wait where nobody else can come
                self.hold(cells[pos], t, t + wait)
                t += wait
                continue
            end = pos + first - 1  # stop short, keeping the stop cell until the way is free
            while end > pos:
                f2, stop, _ = attempt(end, 1.0, WAIT_S, None, min(free_at, t + MAX_WAIT_S) + leave)
                if f2 < 0:
                    t, pos = stop, end
                    break
                if f2 == 0:
                    raise PlanFailed("own cell taken (stop short)")
                end = pos + f2 - 1
            else:
                self.hold(cells[pos], t, t + wait + leave)
                t += wait
        raise PlanFailed("too many waits")

    def _add_run(self, cell: int, d: int, distance: float, v: float, a: float, t: float, theta: float) -> None:
        total, ta, vp = trapezoid(distance, v, a)
        x, y = self._centre(cell)
        ux, uy = STEP[d]
        scale = min(1.0, (distance / 6.0) ** 2)
        wob = self.wobble_m * scale * min(2.0, max(-2.0, float(self.rng.standard_normal())))
        self.prims.append((t, total, x, y, theta, float(ux), float(uy), 0.0, distance, vp, a, ta, wob))
        self.moving_s += total

    def _centre(self, cell: int) -> tuple[float, float]:
        w, L = self.layout.width, self.layout.cell_m
        return (cell % w + 0.5) * L, (cell // w + 0.5) * L
