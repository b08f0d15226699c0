"""A training stage in a child process: ``python [-m torch.distributed.run ...] -m pincode train STAGE ...``.

A launcher is named, never given as a command line (a flow run's parameter carries the name, and
anyone who can start a run sets it), from a fixed allowlist:

``local`` (or empty)       the stage runs in the caller's process (nothing to launch here).
``subprocess``             ``python -m pincode train STAGE ...`` in a child process of this interpreter.
``torchrun-N``             the same under ``torch.distributed.run --standalone --nproc_per_node N``
                           (1..64): DDP on one host (docs/training.md).

:func:`launch_stage` runs the child, hands each line of its output (stdout and stderr merged: its
progress line with step, losses, windows/s and ETA) to a callback as it comes, and returns the
stage's result document.
"""

from __future__ import annotations

import logging
import re
import subprocess
import sys
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pincode.core.errors import ConfigError, DataError
from pincode.train.logger import Logger

LAUNCHER_NAMES = "local, subprocess or torchrun-N"
MAX_PROCESSES = 64
CHILD_TAIL_LINES = 200
"""Lines of a launched stage's output kept for its error message."""
LAUNCHED_LOGGER = "pincode.train.launched"
"""The logger a child's lines go to at INFO when no ``on_line`` callback is given."""

_TORCHRUN = re.compile(r"torchrun-(\d+)")


def _processes(name: str) -> int:
    found = _TORCHRUN.fullmatch(name)
    n = int(found.group(1)) if found else 0
    if not 1 <= n <= MAX_PROCESSES:
        raise ConfigError(f"train_launcher {name!r}: the count must be between 1 and {MAX_PROCESSES}")
    return n


def check_launcher(name: str) -> str:
    """``name`` normalised (empty means ``local``) if it is an allowed launcher name; ConfigError otherwise."""
    name = (name or "local").strip()
    if name in ("local", "subprocess"):
        return name
    if name.startswith("torchrun-"):
        _processes(name)
        return name
    raise ConfigError(f"train_launcher {name!r}: not an allowed name; use {LAUNCHER_NAMES}")


def is_launched(name: str) -> bool:
    """True when launcher ``name`` starts a process (``subprocess``, ``torchrun-N``), False for ``local``."""
    return check_launcher(name) != "local"


def launcher_argv(name: str) -> list[str]:
    """The interpreter prefix of a stage run under launcher ``name`` (``-m pincode ...`` follows); [] for ``local``."""
    name = check_launcher(name)
    if name == "local":
        return []
    if name == "subprocess":
        return [sys.executable]
    n = _processes(name)
    return [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", str(n)]


def run_forwarding(cmd: list[str], on_line: Callable[[str], None]) -> tuple[int, list[str]]:
    """Run ``cmd`` with stdout and stderr merged, calling ``on_line`` with each non-empty line (trailing
    blanks stripped) as it arrives; the exit status and the last :data:`CHILD_TAIL_LINES` lines."""
    tail: deque[str] = deque(maxlen=CHILD_TAIL_LINES)
    with subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1, errors="replace"
    ) as proc:
        assert proc.stdout is not None
        for raw in proc.stdout:
            line = raw.rstrip()
            if line:
                tail.append(line)
                on_line(line)
        returncode = proc.wait()
    return returncode, list(tail)


def stage_command(
    launcher: str,
    stage: str,
    dataset_path: str,
    out_dir: str,
    profile: str,
    result_json: str | Path,
    run_id: str | None = None,
) -> list[str]:
    """The command line of ``pincode train STAGE`` under ``launcher`` (resumed from its checkpoint, its
    result written as JSON to ``result_json``, its per-step metrics into MLflow run ``run_id`` if given)."""
    prefix = launcher_argv(launcher)
    if not prefix:
        raise ValueError("launching needs a launcher that starts a process (subprocess, torchrun-N): not 'local'")
    return [
        *prefix,
        "-m",
        "pincode",
        "train",
        stage,
        "--dataset",
        dataset_path,
        "--out",
        out_dir,
        "--profile",
        profile,
        "--resume",
        "--json",
        str(result_json),
        *(["--tracking-run", run_id] if run_id else []),
    ]


def launch_stage(
    launcher: str,
    stage: str,
    dataset_path: str,
    out_dir: str,
    profile: str,
    run_id: str | None = None,
    on_line: Callable[[str], None] | None = None,
    logger: Logger | None = None,
) -> dict[str, Any]:
    """Run ``pincode train STAGE`` (``ae``, ``cde``, ``known``, ``curriculum``) of ``profile`` under the
    launcher named ``launcher``; the stage's result document (``pincode train --json``) with
    ``"outputs": [artifact]``.

    Each line of the child's output goes to ``on_line`` as it comes (default: INFO records of the
    :data:`LAUNCHED_LOGGER` logger). The child logs the stage's per-step metrics into MLflow run
    ``run_id`` itself (``--tracking-run``); its final metrics (``<stage>/final_<name>``, at its last
    step) then go to ``logger`` when one is given. A ``PincodeError`` in the child (exit status 2, or
    its ``error:`` line under torchrun) becomes a ``DataError``; any other failure a ``RuntimeError``;
    both carry the last lines of its output.
    """
    import json
    import tempfile

    forward = on_line or logging.getLogger(LAUNCHED_LOGGER).info
    with tempfile.TemporaryDirectory() as tmp:
        doc = Path(tmp) / "result.json"
        cmd = stage_command(launcher, stage, dataset_path, out_dir, profile, doc, run_id)
        returncode, lines = run_forwarding(cmd, forward)
        if returncode != 0:
            tail = "\n".join(lines)[-2000:]
            user_error = returncode == 2 or any(line.startswith("error: ") for line in lines)
            error = DataError if user_error else RuntimeError
            raise error(f"train {stage} under {launcher!r} failed with exit status {returncode}: {tail}")
        result = json.loads(doc.read_text())
    if logger is not None:
        logger.log_metrics(
            {f"{result['stage']}/final_{k}": v for k, v in result["metrics"].items()}, step=int(result["steps"])
        )
    result["outputs"] = [result["artifact"]]
    return result
