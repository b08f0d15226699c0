"""Space-time reservation table on grid cells: who may be in which cell when.

Each cell keeps the intervals ``[t_in, t_out, robot]`` [s], sorted by start, for which robots reserved
it; intervals that are over are pruned as the simulation clock advances. A robot parked at a dead end (bay, pod)
holds its cell open-ended with a *park* entry until it next moves. Plans are committed in the
order they are made (prioritised planning), so every committed plan is collision-free against
all earlier ones. Pure Python on purpose: the lists are short and numpy's per-call overhead
would dominate.
"""

from __future__ import annotations

import bisect
from bisect import bisect_left
from operator import itemgetter

_start = itemgetter(0)


class PlanFailed(Exception):
    """A plan cannot be completed against the current reservations (the caller retries later)."""


HORIZON_S = 3600.0
"""Plans may not reserve further ahead than this."""


class Reservations:
    """The reservation table of one simulated day (``n_cells`` grid cells)."""

    def __init__(self, n_cells: int) -> None:
        self.cells: list[list[list]] = [[] for _ in range(n_cells)]
        self.park_holder = [-1] * n_cells
        self.park_since = [0.0] * n_cells
        self.longest = [0.0] * n_cells
        self.now = 0.0

    def advance(self, t: float) -> None:
        """Move the clock to ``t`` [s] (intervals that ended are pruned lazily)."""
        self.now = max(self.now, t)

    def first_conflict(self, cells, t_in, t_out, me: int) -> tuple[int, float]:
        """``(k, free_at)``: the first of ``cells`` held by another robot during ``[t_in[k], t_out[k]]``
        and when that hold ends (``inf`` for a parked robot); ``(-1, 0.0)`` when all are free."""
        now = self.now - 5.0
        table, holder, since, longest = self.cells, self.park_holder, self.park_since, self.longest
        for k, c in enumerate(cells):
            a, b = t_in[k], t_out[k]
            if b - self.now > HORIZON_S:
                raise PlanFailed("beyond the reservation horizon")
            h = holder[c]
            if h != -1 and h != me and since[c] < b:
                return k, float("inf")
            lst = table[c]
            if lst:
                if lst[0][1] < now:
                    drop = 0
                    while drop < len(lst) and lst[drop][1] < now:
                        drop += 1
                    del lst[:drop]
                i = bisect_left(lst, a - longest[c], key=_start) if len(lst) > 8 else 0
                for j in range(i, len(lst)):
                    iv = lst[j]
                    if iv[0] >= b:
                        break
                    if a < iv[1] and iv[2] != me:
                        return k, iv[1]
        return -1, 0.0

    def free_after(self, cell: int, t: float, duration: float, me: int) -> float:
        """Earliest time ``>= t`` from which ``cell`` is free of other robots for ``duration`` seconds."""
        h = self.park_holder[cell]
        if h != -1 and h != me:
            return float("inf")
        start = t
        for iv in self.cells[cell]:
            if iv[2] == me or iv[1] <= start:
                continue
            if iv[0] >= start + duration:
                break
            start = iv[1]
        return start

    def commit(self, cells, t_in, t_out, me: int) -> list:
        """Reserve ``cells`` for ``me`` over the intervals; returns a token for :meth:`rollback`."""
        token = []
        table, longest = self.cells, self.longest
        for k, c in enumerate(cells):
            iv = [t_in[k], t_out[k], me]
            if iv[1] - iv[0] > longest[c]:
                longest[c] = iv[1] - iv[0]
            lst = table[c]
            if not lst or lst[-1][0] <= iv[0]:
                lst.append(iv)
            else:
                bisect.insort(lst, iv)
            token.append((c, iv))
        return token

    def rollback(self, tokens: list) -> None:
        """Undo commits (a failed plan)."""
        for token in tokens:
            for c, iv in token:
                lst = self.cells[c]
                for i in range(len(lst) - 1, -1, -1):
                    if lst[i] is iv:
                        del lst[i]
                        break

    def holders(self, cell: int, t: float) -> list[int]:
        """Robots holding ``cell`` at time ``t`` (for tests and diagnostics)."""
        out = [iv[2] for iv in self.cells[cell] if iv[0] <= t <= iv[1]]
        if self.park_holder[cell] != -1 and self.park_since[cell] <= t:
            out.append(self.park_holder[cell])
        return out

    def park(self, cell: int, me: int, t: float) -> None:
        """``me`` holds ``cell`` from ``t`` until :meth:`unpark`."""
        self.park_holder[cell] = me
        self.park_since[cell] = t

    def unpark(self, cell: int) -> None:
        self.park_holder[cell] = -1
