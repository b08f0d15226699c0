"""Scenario 1: ``kill -9`` during ingest at seeded points; the rerun converges to the clean lake.

A clean run of the second delivery over the first one's lake records every fault point it passes
(``PINCODE_FAULT_TRACE``). ``--count`` points (default 20, or env ``PINCODE_KILL_COUNT``; seed
``PINCODE_KILL_SEED``, default 0) are drawn round-robin from five phases: read, validate, write,
publish, catalog commit. For each: copy the first lake, run ``pincode ingest`` in a child process
that SIGKILLs itself at the point, check what a reader can see, rerun without a fault, compare.
"""

from __future__ import annotations

import os
import random
import shutil
import threading
import time
from pathlib import Path

import pytest

from pincode.lake import layout
from pincode.lake.duck import connect
from pincode.lake.views import fetch_consistent, open_lake
from tests.reliability import fleet
from tests.reliability.lakecheck import invariants, lake_fingerprint, readable_everywhere

PHASES = {
    "read": ("lake.ingest.recovered", "lake.ingest.planned", "lake.land.read"),
    "validate": ("lake.land.validate",),
    "write": ("lake.land.write", "lake.land.undated", "lake.ingest.landed", "lake.commit.move_fragment",
              "atomic.file.before_replace", "lake.publish.write_group"),
    "publish": ("lake.publish.staged", "lake.publish.before_swap", "atomic.dir.before_swap",
                "lake.publish.between_swaps", "lake.publish.swapped"),
    "catalog": ("lake.commit.before_catalog", "lake.catalog.before_commit", "lake.commit.after_catalog",
                "lake.ingest.committed", "lake.publish.before_catalog", "lake.publish.recorded",
                "lake.ingest.published", "lake.ingest.marked", "lake.ingest.before_finish"),
}
SIGNATURE_SQL = ("select date, count(*), sum(hash(robot_id, ts, x, y, theta, v, omega)) from poses group by date")
QUARANTINE_SQL = "select date, count(*) from quarantine where date is not null group by date"


def kill_count(config) -> int:
    """``--count``, else env ``PINCODE_KILL_COUNT``, else 20 (the CI size)."""
    return config.getoption("--count") or int(os.environ.get("PINCODE_KILL_COUNT", "20"))


def draw_points(trace: list[tuple[str, int]], count: int, seed: int) -> list[tuple[str, str, int]]:
    """``count`` distinct ``(phase, name, hit)`` from the trace, round-robin over phases (seeded)."""
    rng = random.Random(seed)
    pools = {phase: [(n, h) for n, h in trace if n in names] for phase, names in PHASES.items()}
    for phase, pool in pools.items():
        assert pool, f"the clean run passed no fault point of phase {phase}"
        rng.shuffle(pool)
    drawn, order = [], list(PHASES)
    while len(drawn) < count and any(pools.values()):
        for phase in order:
            if pools[phase] and len(drawn) < count:
                drawn.append((phase, *pools[phase].pop()))
    return drawn


def signatures(lake: Path, con=None) -> tuple[dict, dict]:
    """Per-day poses signature (rows, hash sum) and per-day quarantine rows, read as ``pincode sql``
    reads (:func:`pincode.lake.views.fetch_consistent` over the views)."""
    own = con is None
    con = open_lake(lake) if own else con
    try:
        poses = {row[0]: row[1:] for row in fetch_consistent(con, SIGNATURE_SQL)[1]}
        quarantine = {row[0]: row[1] for row in fetch_consistent(con, QUARANTINE_SQL)[1]}
    finally:
        if own:
            con.close()
    return poses, quarantine


class Reader(threading.Thread):
    """Polls the views of the lake under test; records failures and days that match no version."""

    def __init__(self, allowed_poses: dict, allowed_quarantine: dict) -> None:
        super().__init__(daemon=True)
        self.allowed_poses, self.allowed_quarantine = allowed_poses, allowed_quarantine
        self.lake: Path | None = None
        self.stop = threading.Event()
        self.errors: list[str] = []
        self.polls = 0

    def run(self) -> None:
        con, opened = None, None
        while not self.stop.is_set():
            lake = self.lake
            if lake is None:
                time.sleep(0.005)
                continue
            try:
                if opened != lake:
                    if con is not None:
                        con.close()
                    con, opened = open_lake(lake), lake
                poses, quarantine = signatures(lake, con)
            except Exception as exc:  # noqa: BLE001 - any reader failure is a finding
                self.errors.append(f"{lake.name}: reader failed: {exc}")
                continue
            self.polls += 1
            for day, sig in poses.items():
                if sig not in self.allowed_poses.get(day, ()):
                    self.errors.append(f"{lake.name}: day {day} is mixed: {sig} is neither version")
            for day in self.allowed_poses:
                if day not in poses and None not in self.allowed_poses[day]:
                    self.errors.append(f"{lake.name}: published day {day} vanished")
            for day, rows in quarantine.items():
                if rows not in self.allowed_quarantine.get(day, ()):
                    self.errors.append(f"{lake.name}: quarantine of {day} is mixed: {rows} rows")
            time.sleep(0.15)  # leave the CPU to the ingest under test (a poll costs ~20 ms of CPU)
        if con is not None:
            con.close()


@pytest.fixture(scope="module")
def world(tmp_path_factory, runner):
    """The first lake, the clean second-delivery lake, its fingerprint and its fault-point trace."""
    root = tmp_path_factory.mktemp("kill")
    source = fleet.first_delivery(root / "source")
    profile = fleet.write_profile(root)
    first = root / "lake-first"
    assert runner.ingest(source, first, profile, root / "first.log") == 0, (root / "first.log").read_text()
    fleet.second_delivery(source)
    clean = root / "lake-clean"
    shutil.copytree(first, clean)
    trace = root / "trace.txt"
    assert runner.ingest(source, clean, profile, root / "clean.log", PINCODE_FAULT_TRACE=str(trace)) == 0
    assert invariants(clean) == []
    points = [(name, int(hit)) for name, hit in (line.split() for line in trace.read_text().splitlines())]
    before, after = signatures(first), signatures(clean)
    allowed_poses = {day: {before[0].get(day), after[0].get(day)} for day in set(before[0]) | set(after[0])}
    allowed_quarantine = {day: {before[1].get(day), after[1].get(day)} for day in set(before[1]) | set(after[1])}
    return dict(root=root, source=source, profile=profile, first=first, fingerprint=lake_fingerprint(clean),
                points=points, allowed=(allowed_poses, allowed_quarantine), changed=before != after)


def test_clean_second_run_changes_every_day_kind(world):
    """Pass: the delivery the kills interrupt really changes published days (so a mixed or old day
    would be caught) and passes fault points of every phase."""
    assert world["changed"]
    allowed_poses, _ = world["allowed"]
    assert all(len(versions) == 2 for versions in allowed_poses.values())  # every day differs before/after
    names = {name for name, _ in world["points"]}
    assert all(names & set(points) for points in PHASES.values())


def test_kill_at_seeded_points_then_rerun_equals_the_clean_lake(world, runner, request):
    """Pass, for every drawn kill point (20 by default): the killed child died by SIGKILL at the
    point; right after the kill every file a reader's glob reaches reads whole; the rerun succeeds
    and its lake fingerprint (catalog content rows + published file contents) equals the clean run's;
    no duplicate keys or file rows, no leftovers, catalog partitions = files on disk, no dirty day;
    the killed run is never recorded as succeeded. A reader polling the views through all kills
    and reruns never fails and never sees a day that is neither its old nor its new version."""
    count = kill_count(request.config)
    seed = int(os.environ.get("PINCODE_KILL_SEED", "0"))
    drawn = draw_points(world["points"], count, seed)
    assert len(drawn) == min(count, len(world["points"]))
    reader = Reader(*world["allowed"])
    reader.start()
    failures, survived = [], 0
    try:
        for k, (phase, name, hit) in enumerate(drawn):
            lake = world["root"] / f"lake-kill-{k:03d}"
            shutil.copytree(world["first"], lake)
            reader.lake = lake
            log = world["root"] / f"kill-{k:03d}.log"
            status = runner.ingest(world["source"], lake, world["profile"], log, PINCODE_FAULT=f"{name}@{hit}:kill")
            where = f"kill {k} ({phase}: {name}@{hit})"
            if status != -9:
                failures.append(f"{where}: exit {status}, not SIGKILL: {log.read_text()[-500:]}")
                continue
            partial = readable_everywhere(lake)
            status = runner.ingest(world["source"], lake, world["profile"], log)
            if status != 0:
                failures.append(f"{where}: rerun exit {status}: {log.read_text()[-800:]}")
                continue
            problems = partial + invariants(lake)
            if lake_fingerprint(lake) != world["fingerprint"]:
                problems.append("lake fingerprint differs from the clean run")
            con = connect(layout.catalog_path(lake), read_only=True)
            succeeded = con.execute("select count(*) from runs where status = 'succeeded'").fetchall()[0][0]
            con.close()
            if succeeded != 2:
                problems.append(f"{succeeded} succeeded runs recorded, expected 2 (first + rerun)")
            if problems:
                failures.append(f"{where}: {problems}")
            else:
                survived += 1
    finally:
        reader.stop.set()
        reader.join(timeout=30)
    phases = {phase: sum(1 for d in drawn if d[0] == phase) for phase in PHASES}
    print(f"kill points survived: {survived} of {len(drawn)} {phases}; reader polls: {reader.polls}, "
          f"reader errors: {len(reader.errors)}")
    assert not failures, "\n".join(failures)
    assert not reader.errors, "\n".join(reader.errors[:10])
    assert reader.polls > 0


def test_a_second_kill_during_recovery_still_converges(world, runner):
    """Pass: for 3 seeded pairs of points, the ingest is killed at the first, its rerun is killed
    again at the second (where the recovering run reaches it), and a third run gives the clean
    lake's fingerprint with every invariant holding."""
    rng = random.Random(int(os.environ.get("PINCODE_KILL_SEED", "0")) + 1)
    later = [(n, h) for n, h in world["points"] if n in PHASES["publish"] + PHASES["catalog"]]
    failures, reached = [], 0
    for k in range(3):
        first, second = rng.choice(world["points"]), rng.choice(later)
        lake = world["root"] / f"lake-double-{k}"
        shutil.copytree(world["first"], lake)
        log = world["root"] / f"double-{k}.log"
        where = f"pair {k} ({first[0]}@{first[1]} then {second[0]}@{second[1]})"
        statuses = [runner.ingest(world["source"], lake, world["profile"], log, PINCODE_FAULT=f"{n}@{h}:kill")
                    for n, h in (first, second)]
        statuses.append(runner.ingest(world["source"], lake, world["profile"], log))
        reached += statuses[1] == -9
        problems = invariants(lake) if statuses[0] == -9 and statuses[1] in (0, -9) and statuses[2] == 0 else [statuses]
        if not problems and lake_fingerprint(lake) != world["fingerprint"]:
            problems.append("lake fingerprint differs from the clean run")
        if problems:
            failures.append(f"{where}: {problems} {log.read_text()[-500:]}")
    print(f"double kills: 3 pairs, second point reached in {reached}")
    assert not failures, "\n".join(failures)
