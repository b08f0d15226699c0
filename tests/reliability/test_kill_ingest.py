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
    "write": (
        "lake.land.write",
        "lake.land.undated",
        "lake.ingest.landed",
        "lake.commit.move_fragment",
        "atomic.file.before_replace",
        "lake.publish.write_group",
    ),
    "publish": (
        "lake.publish.staged",
        "lake.publish.before_swap",
        "atomic.dir.before_swap",
        "lake.publish.between_swaps",
        "lake.publish.swapped",
    ),
    "catalog": (
        "lake.commit.before_catalog",
        "lake.catalog.before_commit",
        "lake.commit.after_catalog",
        "lake.ingest.committed",
        "lake.publish.before_catalog",
        "lake.publish.recorded",
        "lake.ingest.published",
        "lake.ingest.marked",
        "lake.ingest.before_finish",
    ),
}
SIGNATURE_SQL = "select date, count(*), sum(hash(robot_id, ts, x, y, theta, v, omega)) from poses group by date"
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
    """Polls the views of the lake under test; records failures and days that match no version.

    ``polls_by_lake[name]`` counts the answered polls of each lake; ``last_started[name]`` is the
    sequence number (``started`` at its start) of the latest answered poll of that lake, so
    :meth:`wait_for_poll_after` can tell a poll that began after a given moment.
    """

    def __init__(self, allowed_poses: dict, allowed_quarantine: dict) -> None:
        super().__init__(daemon=True)
        self.allowed_poses, self.allowed_quarantine = allowed_poses, allowed_quarantine
        self.lake: Path | None = None
        self.stop = threading.Event()
        self.errors: list[str] = []
        self.polls = 0
        self.polls_by_lake: dict[str, int] = {}
        self.started = 0
        self.last_started: dict[str, int] = {}

    def wait_for_poll_after(self, lake: Path, mark: int, timeout_s: float = 10.0) -> bool:
        """Wait until a poll of ``lake`` that started after sequence number ``mark`` has answered."""
        end = time.monotonic() + timeout_s
        while self.last_started.get(lake.name, -1) <= mark:
            if time.monotonic() > end or not self.is_alive():
                return False
            time.sleep(0.01)
        return True

    def run(self) -> None:
        con, opened = None, None
        while not self.stop.is_set():
            lake = self.lake
            if lake is None:
                time.sleep(0.005)
                continue
            self.started += 1
            seq = self.started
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
            self.polls_by_lake[lake.name] = self.polls_by_lake.get(lake.name, 0) + 1
            self.last_started[lake.name] = seq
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
    return dict(
        root=root,
        source=source,
        profile=profile,
        first=first,
        fingerprint=lake_fingerprint(clean),
        points=points,
        allowed=(allowed_poses, allowed_quarantine),
        changed=before != after,
    )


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
    and reruns never fails and never sees a day that is neither its old nor its new version, and
    it answers at least one poll of every killed lake that began after the kill (so each killed
    state was seen by a reader, not only the reruns)."""
    count = kill_count(request.config)
    seed = int(os.environ.get("PINCODE_KILL_SEED", "0"))
    drawn = draw_points(world["points"], count, seed)
    assert len(drawn) == min(count, len(world["points"]))
    reader = Reader(*world["allowed"])
    reader.start()
    failures, survived, unseen = [], 0, []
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
            if not reader.wait_for_poll_after(lake, reader.started):
                unseen.append(where)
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
    fewest = min((reader.polls_by_lake.get(f"lake-kill-{k:03d}", 0) for k in range(len(drawn))), default=0)
    print(
        f"kill points survived: {survived} of {len(drawn)} {phases}; reader polls: {reader.polls} "
        f"(fewest in one kill round: {fewest}), reader errors: {len(reader.errors)}"
    )
    assert not failures, "\n".join(failures)
    assert not reader.errors, "\n".join(reader.errors[:10])
    assert unseen == [], f"no reader poll began after these kills: {unseen}"


def test_a_second_kill_during_recovery_still_converges(world, runner):
    """Pass: for 3 seeded pairs of points, the ingest is killed at the first, its rerun is killed
    again at the second, and a third run gives the clean lake's fingerprint with every invariant
    holding. The second point is drawn from the publish and catalog points that a rerun of the
    killed lake passes (traced on a copy), so in every pair both kills fire: the first and the
    second run each die by SIGKILL."""
    rng = random.Random(int(os.environ.get("PINCODE_KILL_SEED", "0")) + 1)
    later = PHASES["publish"] + PHASES["catalog"]
    root, failures = world["root"], []

    def ingest(lake: Path, log: Path, **env: str) -> int:
        return runner.ingest(world["source"], lake, world["profile"], log, **env)

    for k in range(3):
        first = rng.choice(world["points"])
        lake, log = root / f"lake-double-{k}", root / f"double-{k}.log"
        shutil.copytree(world["first"], lake)
        status = ingest(lake, log, PINCODE_FAULT=f"{first[0]}@{first[1]}:kill")
        if status != -9:
            failures.append(f"pair {k}: first run ({first}) exit {status}, not SIGKILL: {log.read_text()[-500:]}")
            continue
        probe, trace = root / f"lake-double-{k}-probe", root / f"double-{k}.trace"
        shutil.copytree(lake, probe)
        status = ingest(probe, log, PINCODE_FAULT_TRACE=str(trace))
        recovery = [(n, int(h)) for n, h in (line.split() for line in trace.read_text().splitlines()) if n in later]
        if status != 0 or not recovery:
            failures.append(f"pair {k}: traced rerun exit {status}, {len(recovery)} publish/catalog points")
            continue
        second = rng.choice(recovery)
        where = f"pair {k} ({first[0]}@{first[1]} then {second[0]}@{second[1]})"
        statuses = [ingest(lake, log, PINCODE_FAULT=f"{second[0]}@{second[1]}:kill"), ingest(lake, log)]
        if statuses != [-9, 0]:
            failures.append(f"{where}: second, third run exit {statuses}, expected [-9, 0]: {log.read_text()[-500:]}")
            continue
        problems = invariants(lake)
        if lake_fingerprint(lake) != world["fingerprint"]:
            problems.append("lake fingerprint differs from the clean run")
        if problems:
            failures.append(f"{where}: {problems} {log.read_text()[-500:]}")
    print(f"double kills: 3 pairs, {3 - len(failures)} killed twice and converged")
    assert not failures, "\n".join(failures)
