"""The parametric warehouse: a grid of cells with storage blocks, one-way aisles, stations, bays.

Grid coordinates are ``(col, row)``; cell ``(c, r)`` has its centre at ``((c + 0.5) L, (r + 0.5) L)``
metres with ``L = cell_m`` (x east, y north). Cell id is ``r * width + c``.

Plan view (``Q`` = queue cells, ``P`` = pod, ``S`` = station, ``H`` = home bay, ``C`` = charger)::

      H H H H H H H H H H H H H          north bays (homes)
    + = = = = = = = = = = = = = +        horizontal aisles alternate east / west
    | P P P P P | P P P P P |   |  C     vertical aisles alternate north / south
    | P P P P P | P P P P P |   |  C     east bays (chargers, then homes)
 S Q Q Q Q = = = = = = = = = = =+
 x x x x x|                          each station: a west-bound queue row ending at the station
      H H H H H H H H H H H H H          cell, one step south, an east-bound exit row back
                                          (south bays: homes)

Blocks are 2 rows x 5 columns of pods; every pod touches exactly one horizontal aisle, from which
it is entered (a robot drives under it). The perimeter aisles form a counter-clockwise one-way
ring and the interior aisles alternate direction (a strongly connected Manhattan grid), which removes head-on
conflicts and makes intersections the places where robots
yield. Bays and pods are dead ends entered through a two-way connector. The number of blocks,
stations, chargers and bays grows with the fleet.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pincode.sim.config import SimConfig

E, N, W, S = 0, 1, 2, 3
"""Headings as direction indices; heading angle = index * pi / 2."""
STEP = ((1, 0), (0, 1), (-1, 0), (0, -1))
"""(dc, dr) of one move in each direction."""

BLOCK_ROWS, BLOCK_COLS = 2, 5

# cell kinds
EMPTY, LANE, POD, STATION, QUEUE, EXIT, BAY = range(7)


@dataclasses.dataclass(frozen=True)
class Layout:
    """A warehouse floor. Arrays are indexed by cell id (``row * width + col``)."""

    width: int
    """Columns."""
    height: int
    """Rows."""
    cell_m: float
    """Cell side [m]."""
    kind: np.ndarray
    """(cells,) int8 cell kind (EMPTY, LANE, POD, STATION, QUEUE, EXIT, BAY)."""
    edges: tuple[tuple[int, int, int], ...]
    """Directed moves ``(from_cell, to_cell, direction)``."""
    pods: np.ndarray
    """(pods,) cell ids of storage pods."""
    pod_entry: np.ndarray
    """(pods,) heading with which a robot enters each pod."""
    stations: np.ndarray
    """(stations,) cell ids of pick stations (entered heading west)."""
    homes: np.ndarray
    """(robots,) cell id of each robot's home bay."""
    home_entry: np.ndarray
    """(robots,) heading with which a robot enters its home bay."""
    chargers: np.ndarray
    """(chargers,) cell ids of charger bays."""
    charger_entry: np.ndarray
    """(chargers,) entry heading of each charger."""

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    def cell(self, col: int, row: int) -> int:
        return row * self.width + col

    def centre(self, cell: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """Centre ``(x, y)`` [m] of cell ids."""
        cell = np.asarray(cell)
        return (cell % self.width + 0.5) * self.cell_m, (cell // self.width + 0.5) * self.cell_m

    def cell_of(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Cell id containing points ``(x, y)`` [m] (-1 outside the floor)."""
        col = np.floor(np.asarray(x) / self.cell_m).astype(np.int64)
        row = np.floor(np.asarray(y) / self.cell_m).astype(np.int64)
        inside = (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)
        return np.where(inside, row * self.width + col, -1)


def build_layout(config: SimConfig) -> Layout:
    """The floor for ``config.robots`` robots (deterministic; no randomness)."""
    robots = config.robots
    n_pods = max(10, math.ceil(robots * config.pods_per_robot))
    n_blocks = math.ceil(n_pods / (BLOCK_ROWS * BLOCK_COLS))
    n_st = max(1, round(robots / config.robots_per_station))
    n_ch = max(1, math.ceil(robots / config.robots_per_charger))
    by = max(n_st, math.ceil(math.sqrt(n_blocks / 3.0)), 2)
    bx = max(2, math.ceil(n_blocks / by))
    q = config.queue_cells

    def bays(bx_: int) -> int:
        lane_w = bx_ * (BLOCK_COLS + 1) + 1
        return 2 * lane_w + (by * (BLOCK_ROWS + 1) + 1)

    while bays(bx) < robots + n_ch:
        bx += 1

    c0 = q + 1  # west perimeter aisle column
    r0 = 1  # south perimeter aisle row
    c_east = c0 + bx * (BLOCK_COLS + 1)  # east perimeter aisle column
    r_north = r0 + by * (BLOCK_ROWS + 1)  # north perimeter aisle row
    width, height = c_east + 2, r_north + 2
    kind = np.zeros(width * height, dtype=np.int8)
    edges: list[tuple[int, int, int]] = []

    def cid(c: int, r: int) -> int:
        return r * width + c

    def add(c: int, r: int, d: int) -> None:
        dc, dr = STEP[d]
        edges.append((cid(c, r), cid(c + dc, r + dr), d))

    v_cols = [c0 + k * (BLOCK_COLS + 1) for k in range(bx + 1)]
    h_rows = [r0 + k * (BLOCK_ROWS + 1) for k in range(by + 1)]
    for k, c in enumerate(v_cols):
        d = S if k == 0 else N if k == bx else (N if k % 2 else S)
        for r in range(r0, r_north + 1):
            kind[cid(c, r)] = LANE
        rows = range(r0, r_north) if d == N else range(r0 + 1, r_north + 1)
        for r in rows:
            add(c, r, d)
    for k, r in enumerate(h_rows):
        d = E if k == 0 else W if k == by else (W if k % 2 else E)
        for c in range(c0, c_east + 1):
            kind[cid(c, r)] = LANE
        cols = range(c0, c_east) if d == E else range(c0 + 1, c_east + 1)
        for c in cols:
            add(c, r, d)

    pods, pod_entry = [], []
    for bi in range(bx):
        for bj in range(by):
            for dr in range(BLOCK_ROWS):
                for dc in range(BLOCK_COLS):
                    c = v_cols[bi] + 1 + dc
                    r = h_rows[bj] + 1 + dr
                    kind[cid(c, r)] = POD
                    if dr == 0:  # touches the aisle below: enter heading north
                        add(c, r - 1, N)
                        add(c, r, S)
                        pod_entry.append(N)
                    else:  # touches the aisle above: enter heading south
                        add(c, r + 1, S)
                        add(c, r, N)
                        pod_entry.append(S)
                    pods.append(cid(c, r))

    stations = []
    span = r_north - r0 - 1
    for i in range(n_st):
        rq = r0 + 2 + (i * span) // n_st if n_st > 1 else r0 + 2 + span // 2 - 1
        rq = max(r0 + 1, min(rq, r_north))
        for c in range(1, c0):
            kind[cid(c, rq)] = QUEUE
            kind[cid(c, rq - 1)] = EXIT
        kind[cid(0, rq)] = STATION
        kind[cid(0, rq - 1)] = EXIT
        for c in range(c0, 0, -1):
            add(c, rq, W)
        add(0, rq, S)
        for c in range(0, c0):
            add(c, rq - 1, E)
        stations.append(cid(0, rq))

    east = [(c_east + 1, r) for r in range(r0, r_north + 1)]
    for c, r in east:
        kind[cid(c, r)] = BAY
        add(c - 1, r, E)
        add(c, r, W)
    north = [(c, r_north + 1) for c in range(c0, c_east + 1)]
    south = [(c, r0 - 1) for c in range(c0, c_east + 1)]
    for c, r in north:
        kind[cid(c, r)] = BAY
        add(c, r - 1, N)
        add(c, r, S)
    for c, r in south:
        kind[cid(c, r)] = BAY
        add(c, r + 1, S)
        add(c, r, N)
    # chargers spread over the east bays; homes: north and south bays alternately, then the rest
    east_ids = [cid(c, r) for c, r in east]
    spread = np.linspace(0, len(east_ids) - 1, n_ch).round().astype(int) if n_ch > 1 else np.array([len(east_ids) // 2])
    pick = sorted(set(int(i) for i in spread))
    chargers = [east_ids[i] for i in pick]
    home_pool: list[tuple[int, int]] = []
    for a, b in zip(north, south):
        home_pool += [(cid(*a), N), (cid(*b), S)]
    home_pool += [(e, E) for e in east_ids if e not in chargers]
    homes = home_pool[:robots]
    return Layout(
        width=width,
        height=height,
        cell_m=config.cell_m,
        kind=kind,
        edges=tuple(edges),
        pods=np.array(pods, dtype=np.int64),
        pod_entry=np.array(pod_entry, dtype=np.int64),
        stations=np.array(stations, dtype=np.int64),
        homes=np.array([h for h, _ in homes], dtype=np.int64),
        home_entry=np.array([d for _, d in homes], dtype=np.int64),
        chargers=np.array(chargers, dtype=np.int64),
        charger_entry=np.full(len(chargers), E, dtype=np.int64),
    )
