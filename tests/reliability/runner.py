"""Run ``pincode ingest`` in child processes through the fork server (:mod:`tests.reliability.zygote`)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


class Runner:
    """One fork server; :meth:`ingest` runs one ``pincode ingest`` child and returns its exit status."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("zygote.py"))],
            cwd=ROOT,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            bufsize=1,
        )
        ready = self.proc.stdout.readline()
        if '"ready"' not in ready:
            raise RuntimeError(f"fork server did not start: {ready!r}")

    def run(self, argv: list[str], env: dict[str, str], log: Path) -> int:
        """Exit status of ``pincode ARGV`` (negative: killed by that signal); output appended to ``log``."""
        self.proc.stdin.write(json.dumps({"argv": argv, "env": env, "log": str(log)}) + "\n")
        self.proc.stdin.flush()
        reply = self.proc.stdout.readline()
        if not reply:
            raise RuntimeError("fork server died")
        return json.loads(reply)["exit"]

    def ingest(self, source: Path, lake: Path, profile: Path, log: Path, **env: str) -> int:
        """``pincode ingest SOURCE --lake LAKE --profile PROFILE --quiet`` with extra environment ``env``."""
        return self.run(["ingest", str(source), "--lake", str(lake), "--profile", str(profile), "--quiet"], env, log)

    def close(self) -> None:
        """Stop the fork server (closing its stdin ends its loop)."""
        self.proc.stdin.close()
        self.proc.wait(timeout=30)
