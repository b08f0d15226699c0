"""A run is pinned to the profile it started with: an edit of the profile file mid-run does not reach
its later tasks (``flows.pinned``), on a real Prefect server.

``ingest-month`` reads the tiny profile once; a completion hook of its first task (``ingest``) then
rewrites the file with ``[dataset] max_gap_s = 1`` (the tiny logs step 0.8..1.2 s, so that setting
cuts their segments and changes the 1 Hz table). The day's ``resample-day`` task runs after the edit:
its 1 Hz table must be the one of the original profile (the same flow on an unedited copy), not the
one of the edited profile (the same flow started on the edited file, which does differ).
"""

from __future__ import annotations

import pytest

import flows.ingest_month as ingest_module
from flows.caching import content_hash
from flows.ingest_month import ingest_month
from tests.flows.tiny import DAYS, MONTH, write_profile, write_source

pytestmark = pytest.mark.slow

EDIT = "\n[dataset]\nmax_gap_s = 1.0\n"


def _edited(text: str) -> str:
    """The tiny profile with ``max_gap_s = 1.0`` added to its ``[dataset]`` table."""
    assert text.count("[dataset]\n") == 1
    return text.replace("[dataset]\n", EDIT.lstrip("\n"), 1)


def _run(tmp_path, name, source, profile):
    lake = tmp_path / name
    result = ingest_month(MONTH, str(source), str(lake), str(profile), plans="none")
    assert result["days"] == [DAYS[0]]
    return content_hash(lake, ("poses_1hz",))


def test_an_edit_of_the_profile_mid_run_does_not_reach_the_later_tasks(on_services, tmp_path, monkeypatch):
    source = write_source(tmp_path / "source", robots=2, minutes=5, days=(DAYS[0],))
    original = write_profile(tmp_path / "original.toml")
    edited = tmp_path / "edited.toml"
    edited.write_text(_edited(original.read_text()))
    reference = _run(tmp_path, "lake-original", source, original)
    assert _run(tmp_path, "lake-edited", source, edited) != reference  # the edit matters to resample-day

    live = tmp_path / "live.toml"
    live.write_text(original.read_text())
    edits = []

    def edit_profile(task, task_run, state):  # a Prefect completion hook of the ingest task
        live.write_text(_edited(live.read_text()))
        edits.append(task_run.name)

    monkeypatch.setattr(
        ingest_module, "ingest_range", ingest_module.ingest_range.with_options(on_completion=[edit_profile])
    )
    pinned = _run(tmp_path, "lake-live", source, live)
    assert len(edits) == 1 and live.read_text() == edited.read_text()  # edited after ingest, before resample-day
    assert pinned == reference
