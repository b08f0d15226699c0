"""``replace_dir_atomic``: the day folder never disappears during a swap, with a working fallback."""

from __future__ import annotations

import os
import threading

import pytest

from pincode.core import atomic


def _folder(path, text):
    path.mkdir(parents=True)
    (path / "part-0.parquet").write_text(text)
    return path


def test_exchange_swaps_without_a_rename_aside(tmp_path, monkeypatch):
    final = _folder(tmp_path / "poses" / "date=2025-01-01", "old")
    staged = _folder(tmp_path / ".staging" / "date=2025-01-01", "new")

    def no_rename(*args):
        raise AssertionError("os.rename must not be used when an exchange is possible")

    monkeypatch.setattr(atomic.os, "rename", no_rename)
    atomic.replace_dir_atomic(staged, final)
    assert (final / "part-0.parquet").read_text() == "new"
    assert not staged.exists()


def test_fallback_renames_aside_when_exchange_is_unsupported(tmp_path, monkeypatch):
    final = _folder(tmp_path / "date=2025-01-01", "old")
    staged = _folder(tmp_path / ".tmp-new", "new")
    monkeypatch.setattr(atomic, "exchange_paths", lambda a, b: False)
    atomic.replace_dir_atomic(staged, final)
    assert (final / "part-0.parquet").read_text() == "new"
    assert sorted(os.listdir(tmp_path)) == ["date=2025-01-01"]


def test_new_folder_is_renamed_into_place(tmp_path):
    staged = _folder(tmp_path / ".staging" / "x", "new")
    atomic.replace_dir_atomic(staged, tmp_path / "poses" / "date=2025-01-02")
    assert (tmp_path / "poses" / "date=2025-01-02" / "part-0.parquet").read_text() == "new"


def test_reader_never_sees_a_missing_or_mixed_day(tmp_path):
    if atomic._exchange_function() is None:
        pytest.skip("renameat2 is not available on this platform")
    final = _folder(tmp_path / "poses" / "date=2025-01-01", "v0")
    seen, stop = set(), threading.Event()

    def reader():
        while not stop.is_set():
            try:
                seen.add((final / "part-0.parquet").read_text())
            except FileNotFoundError:
                seen.add("missing")

    thread = threading.Thread(target=reader)
    thread.start()
    try:
        for k in range(1, 300):
            atomic.replace_dir_atomic(_folder(tmp_path / ".staging" / f"v{k}", f"v{k}"), final)
    finally:
        stop.set()
        thread.join()
    assert "missing" not in seen
    assert (final / "part-0.parquet").read_text() == "v299"


def test_remove_dir_atomic(tmp_path):
    final = _folder(tmp_path / "date=2025-01-01", "old")
    atomic.remove_dir_atomic(final, tmp_path / ".staging")
    assert not final.exists()
    atomic.remove_dir_atomic(final)  # absent: nothing to do
