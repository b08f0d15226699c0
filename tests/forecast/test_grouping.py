"""Balanced spatial grouping: sizes, coverage, locality, passengers when R is not a multiple of N."""

import numpy as np
import pytest

from pincode.data.grouping import balanced_groups


def _floor(n_robots: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0, 100, size=(n_robots, 2))


@pytest.mark.parametrize("n_robots", [10, 37, 100, 101])
def test_every_group_has_exactly_n_and_every_robot_is_primary_once(n_robots):
    grouping = balanced_groups(_floor(n_robots), group_size=10)
    assert grouping.members.shape == (-(-n_robots // 10), 10)
    primaries = grouping.members[grouping.primary]
    assert sorted(primaries.tolist()) == list(range(n_robots))
    # no robot twice inside one group
    for row in grouping.members:
        assert len(set(row.tolist())) == 10


def test_groups_follow_space_for_separated_clusters():
    rng = np.random.default_rng(1)
    centres = np.array([[0, 0], [500, 0], [0, 500]])
    positions = np.concatenate([c + rng.normal(0, 2, size=(10, 2)) for c in centres])
    order = rng.permutation(30)
    grouping = balanced_groups(positions[order], group_size=10)
    cluster_of = (np.arange(30) // 10)[order]
    for row in grouping.members:
        assert len(set(cluster_of[row].tolist())) == 1


def test_scatter_returns_each_robots_primary_output():
    grouping = balanced_groups(_floor(23), group_size=10)
    grouped = grouping.members[..., None].astype(float) * 2.0  # output = 2 * robot index
    per_robot = grouping.scatter(grouped)
    assert np.array_equal(per_robot[:, 0], np.arange(23) * 2.0)


def test_permuting_robots_permutes_groups():
    positions = _floor(40, seed=3)
    base = balanced_groups(positions, group_size=10)
    perm = np.random.default_rng(5).permutation(40)
    permuted = balanced_groups(positions[perm], group_size=10)
    groups = {frozenset(row.tolist()) for row in base.members}
    permuted_groups = {frozenset(perm[row].tolist()) for row in permuted.members}
    assert groups == permuted_groups


@pytest.mark.parametrize(
    ("positions", "size", "match"),
    [
        (np.zeros((5, 2)), 10, "cannot fill a group"),
        (np.zeros((5, 3)), 2, "must be \\(robots, 2\\)"),
        (np.full((12, 2), np.nan), 10, "NaN"),
    ],
)
def test_bad_input_is_refused(positions, size, match):
    with pytest.raises(ValueError, match=match):
        balanced_groups(positions, group_size=size)
