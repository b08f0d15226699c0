"""The bench tests never write the repository's benchmark history: each test's runs record to its own file."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _own_history(tmp_path, monkeypatch):
    """``PINCODE_BENCH_HISTORY`` -> a file under the test's tmp_path (inherited by the commands it starts)."""
    monkeypatch.setenv("PINCODE_BENCH_HISTORY", str(tmp_path / "bench-history.jsonl"))
