"""Shortest routes on the aisle graph, with turns priced (a turn means stop, rotate, restart).

A route state is ``(cell, heading)``, id ``cell * 4 + heading``. Moves go one cell forward along
a directed edge of the layout; rotations in place change the heading by +-90 degrees or 180
degrees. One Dijkstra per target on the reversed graph gives, for every state, the next state on
a cheapest route to that target (a next-hop table, ``(targets, states)`` int32). Targets are the
dead ends a task can go to: pods, stations, home bays and chargers, each entered with a single
heading.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from pincode.core.errors import PincodeError
from pincode.sim.layout import EMPTY, Layout

MOVE_COST = 1.0
"""Cost of one cell forward (about 0.9 s at cruise)."""
TURN_COST = 5.0
"""Cost of a 90-degree turn: decelerate, settle, rotate, accelerate (about 4.5 s)."""
UTURN_COST = 7.0
"""Cost of a 180-degree turn in place."""


@dataclasses.dataclass(frozen=True)
class Router:
    """Next-hop tables to every target cell."""

    next_state: np.ndarray
    """(targets, states) int32: next state towards target row; -1 unreachable, -9999 at the target."""
    target_row: dict[int, int]
    """Target cell id -> row of ``next_state``."""
    target_state: np.ndarray
    """(targets,) the state (cell * 4 + heading) in which each target is reached."""

    def route(self, start_state: int, target_cell: int) -> list[int]:
        """States from ``start_state`` to the target's state, both included."""
        row = self.target_row[target_cell]
        goal = int(self.target_state[row])
        nxt = self.next_state[row]
        states = [start_state]
        s = start_state
        guard = nxt.shape[0]
        while s != goal:
            s = int(nxt[s])
            if s < 0 or guard == 0:
                raise PincodeError(f"simulator: no route from state {start_state} to cell {target_cell}")
            states.append(s)
            guard -= 1
        return states


def build_router(layout: Layout) -> Router:
    """Next-hop tables for every pod, station, home and charger of ``layout``."""
    n_states = layout.n_cells * 4
    src: list[int] = []
    dst: list[int] = []
    cost: list[float] = []
    for a, b, d in layout.edges:
        src.append(a * 4 + d)
        dst.append(b * 4 + d)
        cost.append(MOVE_COST)
    used = np.flatnonzero(layout.kind != EMPTY)
    for c in used:
        for d in range(4):
            for dd, w in ((1, TURN_COST), (3, TURN_COST), (2, UTURN_COST)):
                src.append(int(c) * 4 + d)
                dst.append(int(c) * 4 + (d + dd) % 4)
                cost.append(w)
    # reversed graph: an edge b <- a becomes a -> b reversed
    reverse = csr_matrix((np.array(cost), (np.array(dst), np.array(src))), shape=(n_states, n_states))
    targets = [(int(c), int(d)) for c, d in zip(layout.pods, layout.pod_entry)]
    targets += [(int(c), 2) for c in layout.stations]
    targets += [(int(c), int(d)) for c, d in zip(layout.homes, layout.home_entry)]
    targets += [(int(c), int(d)) for c, d in zip(layout.chargers, layout.charger_entry)]
    target_state = np.array([c * 4 + d for c, d in targets], dtype=np.int64)
    next_state = np.empty((len(targets), n_states), dtype=np.int32)
    for lo in range(0, len(targets), 128):
        idx = target_state[lo : lo + 128]
        _, pred = dijkstra(reverse, directed=True, indices=idx, return_predecessors=True)
        next_state[lo : lo + len(idx)] = pred
    return Router(
        next_state=next_state, target_row={c: i for i, (c, _) in enumerate(targets)}, target_state=target_state
    )
