"""One registering process for the registry concurrency test.

``python registry_worker.py URI MODEL_NAME MODEL_FOLDER COUNT WHO OUT`` registers ``COUNT`` versions
of the model folder under ``MODEL_NAME`` (a run, the logged pyfunc, a version, promotion to
``champion`` each) and writes the version numbers it got to ``OUT`` as JSON.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def main() -> None:
    uri, name, folder, count, who, out = sys.argv[1:7]
    from pincode.tracking import Tracker, TrackingConfig

    tracker = Tracker(TrackingConfig(tracking_uri=uri, model_name=name))
    versions = []
    for k in range(int(count)):
        run_id = tracker.start_run(f"{who}-{k}", {"who": who, "k": k})
        version = tracker.register(tracker.log_forecaster(run_id, folder), run_id, {"who": who})
        tracker.end_run(run_id)
        tracker.promote(version, f"concurrency test {who} {k}", by=who)
        versions.append(version)
    Path(out).write_text(json.dumps(versions))


if __name__ == "__main__":
    main()
