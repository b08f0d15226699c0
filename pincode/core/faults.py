"""Fault injection: named points where a test can kill the process or raise an OS error.

Code calls ``fault_point("lake.publish.before_swap")`` at places where a crash or a failing disk
matters. With neither environment variable below set, a call is two dictionary look-ups and
returns: nothing is parsed, counted or written.

``PINCODE_FAULT`` says what to do, as comma-separated rules ``NAME[@HIT]:ACTION``:

- ``NAME`` is a point name, or a prefix ending in ``*`` (``lake.land.*``);
- ``HIT`` (default 1) is which hit of that point in this process fires (1 = the first);
- ``ACTION`` is ``kill`` (SIGKILL the process: no cleanup, no ``finally``), ``enospc`` or
  ``eacces`` (raise that :class:`OSError` at the point), or ``eio``.

``PINCODE_FAULT_TRACE=PATH`` appends one line ``NAME HIT`` per hit to ``PATH`` (the list of points a
run passes, from which tests draw seeded kill points). The trace line is written and flushed
before an action fires.

Root can write through read-only folders, so disk-full and permission errors are injected here,
never provoked.
"""

from __future__ import annotations

import errno
import os
import signal

ENV = "PINCODE_FAULT"
"""Environment variable holding the fault rules."""
TRACE_ENV = "PINCODE_FAULT_TRACE"
"""Environment variable naming a file that records every point hit."""
ACTIONS = ("kill", "enospc", "eacces", "eio")
_ERRNO = {"enospc": errno.ENOSPC, "eacces": errno.EACCES, "eio": errno.EIO}

_hits: dict[str, int] = {}
_parsed: tuple[str, list[tuple[str, int, str]]] | None = None


class FaultSpecError(ValueError):
    """``PINCODE_FAULT`` is malformed (raised at the first point hit, naming the bad rule)."""


def parse_rules(text: str) -> list[tuple[str, int, str]]:
    """``"a.b@2:kill,c.*:enospc"`` -> ``[("a.b", 2, "kill"), ("c.*", 1, "enospc")]``."""
    rules = []
    for raw in text.split(","):
        rule = raw.strip()
        if not rule:
            continue
        name, sep, action = rule.rpartition(":")
        if not sep or not name or action not in ACTIONS:
            raise FaultSpecError(
                f"{ENV}: rule {rule!r} is not NAME[@HIT]:ACTION with ACTION one of {', '.join(ACTIONS)}"
            )
        hit = 1
        if "@" in name:
            name, _, hit_text = name.partition("@")
            try:
                hit = int(hit_text)
            except ValueError:
                raise FaultSpecError(f"{ENV}: rule {rule!r}: HIT {hit_text!r} is not an integer") from None
            if hit < 1:
                raise FaultSpecError(f"{ENV}: rule {rule!r}: HIT must be >= 1")
        rules.append((name, hit, action))
    return rules


def _matches(pattern: str, name: str) -> bool:
    return name.startswith(pattern[:-1]) if pattern.endswith("*") else name == pattern


def fault_point(name: str) -> None:
    """Mark a fault-injection point; acts only when ``PINCODE_FAULT`` or ``PINCODE_FAULT_TRACE`` is set."""
    spec = os.environ.get(ENV)
    trace = os.environ.get(TRACE_ENV)
    if not spec and not trace:
        return
    _fire(name, spec, trace)


def _fire(name: str, spec: str | None, trace: str | None) -> None:
    global _parsed
    hit = _hits.get(name, 0) + 1
    _hits[name] = hit
    if trace:
        with open(trace, "a", encoding="utf-8") as handle:
            handle.write(f"{name} {hit}\n")
            handle.flush()
            os.fsync(handle.fileno())
    if not spec:
        return
    if _parsed is None or _parsed[0] != spec:
        _parsed = (spec, parse_rules(spec))
    for pattern, at, action in _parsed[1]:
        if at == hit and _matches(pattern, name):
            if action == "kill":
                os.kill(os.getpid(), signal.SIGKILL)
            code = _ERRNO[action]
            raise OSError(code, f"{os.strerror(code)} (injected at fault point {name}, hit {hit})")


def reset() -> None:
    """Forget hit counts (tests that inject several faults in one process)."""
    global _parsed
    _hits.clear()
    _parsed = None
