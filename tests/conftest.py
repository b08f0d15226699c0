"""Shared test settings: small thread counts so the suite behaves on a 2-core machine."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OMP_NUM_THREADS", "2")


def pytest_addoption(parser):
    """``--count N``: kill points for tests/reliability (default 24; also env PINCODE_KILL_COUNT)."""
    parser.addoption("--count", type=int, default=None, help="kill points drawn by tests/reliability (default 24)")
