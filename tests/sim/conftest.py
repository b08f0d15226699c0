"""One small simulated run shared by the simulator tests (8 robots, 1 day)."""

from __future__ import annotations

import pytest

from pincode.sim import SimConfig, simulate


@pytest.fixture(scope="session")
def small_config() -> SimConfig:
    return SimConfig(robots=8, days=1, seed=3, workers=1)


@pytest.fixture(scope="session")
def small_run(tmp_path_factory, small_config):
    out = tmp_path_factory.mktemp("sim")
    return simulate(small_config, out)
