"""A fork server for the kill-point tests: imports ``pincode ingest`` once, forks a child per command.

Starting a Python process that imports DuckDB, pyarrow and pandera costs 1-3 s on the CI machine;
forking a process that has only imported them costs milliseconds, so 20+ kill-and-rerun rounds fit
in seconds. Each child is a real separate process running the real CLI entry point
(``pincode.cli.main``) with its own environment (``PINCODE_FAULT`` decides where it SIGKILLs
itself); the parent never runs the code under test and starts no threads, so forking is safe.

Protocol (one JSON object per line): stdin ``{"argv": [...], "env": {...}, "log": path}``, stdout
``{"exit": status}`` where a negative status is the signal that ended the child (-9: SIGKILL).
"""

from __future__ import annotations

import json
import os
import sys


def _child(request: dict) -> None:
    fd = os.open(request["log"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.environ.update(request.get("env", {}))
    code = 0
    try:
        from pincode.cli import main

        main(request["argv"])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # noqa: BLE001 - a crash is reported as exit 1 with its traceback in the log
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def main() -> None:
    """Serve requests from stdin until it closes."""
    import pincode.cli  # noqa: F401 - preload everything `pincode ingest` imports
    import pincode.cli.ingest  # noqa: F401
    import pincode.lake.ingest  # noqa: F401

    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        request = json.loads(line)
        pid = os.fork()
        if pid == 0:
            _child(request)
        _, status = os.waitpid(pid, 0)
        print(json.dumps({"exit": os.waitstatus_to_exitcode(status)}), flush=True)


if __name__ == "__main__":
    main()
