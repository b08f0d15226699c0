"""Fixtures for the reliability suite: a fork server for ``pincode ingest`` children."""

from __future__ import annotations

import pytest

from tests.reliability.runner import Runner


@pytest.fixture(scope="session")
def runner():
    """One fork server for the session (see ``zygote.py``)."""
    server = Runner()
    yield server
    server.close()
