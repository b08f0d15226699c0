"""One registering (or promoting) process for the registry concurrency tests.

``python registry_worker.py URI MODEL_NAME MODEL_FOLDER COUNT WHO OUT`` registers ``COUNT`` versions
of the model folder under ``MODEL_NAME`` (a run, the logged pyfunc, a version, promotion to
``champion`` each) and writes the version numbers it got to ``OUT`` as JSON.

``python registry_worker.py promote URI MODEL_NAME WHO OUT GO VERSION...`` promotes the given
versions one after another, as ``WHO``; it writes ``OUT.ready`` once imported and connected, waits for
the file ``GO`` (so two workers start promoting at the same instant), and writes the versions it
promoted to ``OUT`` as JSON.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path


def register(uri: str, name: str, folder: str, count: str, who: str, out: str) -> None:
    from pincode.forecast.pyfunc import log_forecaster
    from pincode.registry.config import TrackingConfig
    from pincode.registry.tracking import Tracker

    tracker = Tracker(TrackingConfig(tracking_uri=uri, model_name=name))
    versions = []
    for k in range(int(count)):
        run_id = tracker.start_run(f"{who}-{k}", {"who": who, "k": k})
        version = tracker.register(log_forecaster(tracker, run_id, folder), run_id, {"who": who})
        tracker.end_run(run_id)
        tracker.promote(version, f"concurrency test {who} {k}", by=who)
        versions.append(version)
    Path(out).write_text(json.dumps(versions))


def promote(uri: str, name: str, who: str, out: str, go: str, *versions: str) -> None:
    from pincode.registry.config import TrackingConfig
    from pincode.registry.tracking import Tracker

    tracker = Tracker(TrackingConfig(tracking_uri=uri, model_name=name))
    tracker.aliases()  # connected
    Path(out + ".ready").touch()
    deadline = time.monotonic() + 300
    while not Path(go).exists():
        if time.monotonic() > deadline:
            raise SystemExit(f"{who}: no {go} after 300 s")
        time.sleep(0.01)
    for k, version in enumerate(versions):
        tracker.promote(version, f"concurrent promotion {who} {k}", by=who)
    Path(out).write_text(json.dumps(list(versions)))


if __name__ == "__main__":
    if sys.argv[1] == "promote":
        promote(*sys.argv[2:])
    else:
        register(*sys.argv[1:7])
