"""Fixtures for the lake tests (helpers in ``tests/lake/helpers.py``)."""

from __future__ import annotations

import pytest

from pincode.lake.config import IngestConfig


@pytest.fixture
def config() -> IngestConfig:
    """Default rules with thresholds relaxed so that single bad files do not fail a tiny run."""
    return IngestConfig(quarantine_error_fraction=1.0, file_error_fraction=1.0)
