"""The ``ingest-month`` flow on several task runners, timed, and whether their lakes hold the same bytes.

``python -m flows.bench_runners MONTH SOURCE WORKDIR [--runners local,dask:2] [--profile demo]
[--json FILE] [--keep]``: for each runner (``flows.runners``: ``local``, ``threads:N``,
``dask-local``, ``dask:N``, ``dask-cluster``) the month of ``SOURCE`` is ingested and resampled
into a fresh ``WORKDIR/lake-<runner>`` by :func:`flows.ingest_month.run_with`, timed end to end,
and hashed (:func:`flows.caching.content_hash`: paths and bytes of every ``poses`` and
``poses_1hz`` partition); a lake is removed once hashed unless ``--keep`` (a 100-robot month is
about 34 GB). ``pincode bench pipeline`` times the library (serial and ``workers``); this is its
counterpart for the orchestrated path, which the library may not import (it never imports Prefect).

Without ``PREFECT_API_URL`` Prefect starts a temporary server for the run (a few seconds, counted in
no runner's time: it starts before the first one).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from flows.caching import content_hash


def bench_runners(
    month: str, source: str | Path, workdir: str | Path, runners: tuple[str, ...], profile: str, keep: bool = False
) -> dict[str, Any]:
    """``{"month", "profile", "runners": {RUNNER: {"seconds", "days", "content_hash"}}, "same_content_hash"}``."""
    from flows.ingest_month import run_with

    if not runners:
        raise ValueError("bench_runners: name at least one task runner")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    out: dict[str, Any] = {"month": month, "profile": profile, "source": str(source), "runners": {}}
    for runner in runners:
        flow = run_with(runner)  # a bad runner name fails here, before anything is written
        lake = workdir / f"lake-{re.sub(r'[^A-Za-z0-9]+', '-', runner)}"
        shutil.rmtree(lake, ignore_errors=True)
        started = time.perf_counter()
        result = flow(month, str(source), str(lake), profile)
        seconds = time.perf_counter() - started
        out["runners"][runner] = {"seconds": seconds, "days": len(result["days"]), "content_hash": content_hash(lake)}
        if not keep:
            shutil.rmtree(lake, ignore_errors=True)
        print(f"bench runners: {runner}: {seconds:.1f} s, {len(result['days'])} days", file=sys.stderr, flush=True)
    hashes = {r["content_hash"] for r in out["runners"].values()}
    out["same_content_hash"] = len(hashes) == 1
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m flows.bench_runners", description=__doc__.split("\n\n")[0])
    parser.add_argument("month", help="YYYY-MM")
    parser.add_argument("source", help="pose-log folder (as `pincode ingest` reads it)")
    parser.add_argument("workdir", help="where the lakes are written (one at a time unless --keep)")
    parser.add_argument("--runners", default="local,dask:2", help="comma-separated task runners (default local,dask:2)")
    parser.add_argument("--profile", default="demo", help="profile whose [ingest] and [dataset] configure the flow")
    parser.add_argument("--json", dest="json_path", default=None, help="also write the figures as JSON here")
    parser.add_argument("--keep", action="store_true", help="keep each runner's lake")
    args = parser.parse_args(argv)
    runners = tuple(r.strip() for r in args.runners.split(",") if r.strip())
    out = bench_runners(args.month, args.source, args.workdir, runners, args.profile, keep=args.keep)
    for runner, figures in out["runners"].items():
        print(f"{runner:>12}  {figures['seconds']:8.1f} s  {figures['days']:3d} days  {figures['content_hash'][:16]}")
    print(f"same content hash: {str(out['same_content_hash']).lower()}")
    if args.json_path:
        Path(args.json_path).write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    return 0 if out["same_content_hash"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
