"""Balanced spatial grouping of R robots into groups of exactly N, for the ``joint`` layout.

Seeding is farthest-point from the lowest-left robot, so the grouping does not depend on the order
in which robots are listed. The joint model is trained on N robots at once, so a floor of R robots is split into
``G = ceil(R / N)`` groups by their initial positions (balanced k-means: Lloyd iterations whose
assignment step is a minimum-cost assignment of robots to ``N`` slots per centroid, so every group
has exactly its capacity). When ``R`` is not a multiple of ``N``, the short groups are topped up
by *overlap*: the nearest robots of other groups are copied in as passengers whose output is
dropped. We chose overlap over padding with parked virtual robots because a virtual robot is a
pose the model never saw in training (a robot parked where no robot parks) and it shifts the
joint latent of the group; a real neighbour is in-distribution and costs only compute.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist


@dataclass(frozen=True)
class Grouping:
    """The groups of a floor.

    Attributes:
        members: ``(groups, N)`` int indices into the R input robots; every robot appears at least once.
        primary: ``(groups, N)`` bool, True where this slot's output is the robot's forecast
            (each robot is primary in exactly one slot; passengers are False).
    """

    members: np.ndarray
    primary: np.ndarray

    @property
    def n_groups(self) -> int:
        return int(self.members.shape[0])

    def scatter(self, grouped: np.ndarray) -> np.ndarray:
        """Per-group outputs ``(groups, N, ...)`` back to per-robot ``(R, ...)`` from the primary slots."""
        n_robots = int(self.members.max()) + 1
        out = np.empty((n_robots,) + grouped.shape[2:], dtype=grouped.dtype)
        out[self.members[self.primary]] = grouped[self.primary]
        return out


def balanced_groups(positions: np.ndarray, group_size: int, iterations: int = 20) -> Grouping:
    """Group robots by initial position into groups of exactly ``group_size``.

    Args:
        positions: ``(R, 2)`` initial ``x, y`` [m].
        group_size: N, the model's robot count.
        iterations: Lloyd iterations of the balanced k-means.

    Returns:
        A :class:`Grouping` with ``ceil(R / N)`` groups.

    Raises:
        ValueError: on a bad shape, non-finite positions, ``group_size < 1`` or fewer robots than N.
    """
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 2:
        raise ValueError(f"positions must be (robots, 2), got {positions.shape}")
    if not np.isfinite(positions).all():
        raise ValueError("positions contain NaN or infinite values")
    n_robots = positions.shape[0]
    if group_size < 1:
        raise ValueError(f"group_size must be >= 1, got {group_size}")
    if n_robots < group_size:
        raise ValueError(
            f"{n_robots} robots cannot fill a group of {group_size}; the model needs at least {group_size}"
        )
    n_groups = -(-n_robots // group_size)
    # capacities: as equal as possible, summing to R (each <= N)
    capacities = np.full(n_groups, n_robots // n_groups)
    capacities[: n_robots % n_groups] += 1
    centroids = _spread_centroids(positions, n_groups)
    labels = np.zeros(n_robots, dtype=np.int64)
    for _ in range(iterations):
        labels = _balanced_assign(positions, centroids, capacities)
        new = np.stack([positions[labels == g].mean(axis=0) for g in range(n_groups)])
        if np.allclose(new, centroids):
            break
        centroids = new
    return _top_up(positions, labels, n_groups, group_size)


def _spread_centroids(positions: np.ndarray, k: int) -> np.ndarray:
    """Farthest-point seeding from the lowest-left robot: deterministic and independent of input order."""
    chosen = [int(np.lexsort((positions[:, 1], positions[:, 0]))[0])]
    for _ in range(1, k):
        chosen.append(int(np.argmax(cdist(positions, positions[chosen]).min(axis=1))))
    return positions[chosen].copy()


def _balanced_assign(positions: np.ndarray, centroids: np.ndarray, capacities: np.ndarray) -> np.ndarray:
    """Minimum total squared distance assignment with exactly ``capacities[g]`` robots per group."""
    slot_group = np.repeat(np.arange(len(centroids)), capacities)
    cost = cdist(positions, centroids[slot_group], "sqeuclidean")
    rows, cols = linear_sum_assignment(cost)
    labels = np.empty(len(positions), dtype=np.int64)
    labels[rows] = slot_group[cols]
    return labels


def _top_up(positions: np.ndarray, labels: np.ndarray, n_groups: int, group_size: int) -> Grouping:
    """Fill groups smaller than N with the nearest robots of other groups, as passengers."""
    members = np.empty((n_groups, group_size), dtype=np.int64)
    primary = np.zeros((n_groups, group_size), dtype=bool)
    for g in range(n_groups):
        own = np.flatnonzero(labels == g)
        members[g, : len(own)] = own
        primary[g, : len(own)] = True
        missing = group_size - len(own)
        if missing:
            centre = positions[own].mean(axis=0)
            others = np.flatnonzero(labels != g)
            nearest = others[np.argsort(np.linalg.norm(positions[others] - centre, axis=1), kind="stable")[:missing]]
            members[g, len(own) :] = nearest
    return Grouping(members=members, primary=primary)
