"""Write ``requirements.lock``: every package the installed pincode needs at run time, pinned to the version
installed in this environment (the one the test suite passed in), pip-compile style (``# via`` lines).

    .venv/bin/python infra/lock.py            # rewrite requirements.lock
    .venv/bin/python infra/lock.py --check    # exit 1 when the lock differs from this environment

It walks ``pincode``'s requirements (extras such as ``pandera[pandas]`` included, environment markers
evaluated for this interpreter) through the installed distributions' metadata; the test extra is not
in it (production needs no pytest). ``torch`` is pinned without its local label (``2.13.0``, which the
CPU build ``2.13.0+cpu`` satisfies) and ``make setup-locked`` installs it first, as ``make setup`` does,
so that pip never resolves torch by itself (docs/operations.md, "Installing").
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import sys
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "requirements.lock"
HEADER = (
    "# requirements.lock: pincode's run-time environment, pinned (Python {py}, {platform}).\n"
    "# Written by `.venv/bin/python infra/lock.py` from the environment the tests passed in; install with\n"
    "# `make setup-locked` (torch first, then this file, then pincode without dependencies).\n"
)


def closure(root: str = "pincode") -> dict[str, tuple[str, set[str]]]:
    """``{canonical name: (installed version, {names that require it})}`` for everything ``root`` needs."""
    env = default_environment()
    found: dict[str, tuple[str, set[str]]] = {}
    todo: list[tuple[str, frozenset[str], str]] = [(root, frozenset(), "")]
    done: set[tuple[str, frozenset[str]]] = set()
    while todo:
        name, extras, parent = todo.pop()
        key = canonicalize_name(name)
        if parent:
            version = md.version(name)
            found.setdefault(key, (version, set()))[1].add(parent)
        if (key, extras) in done:
            continue
        done.add((key, extras))
        for line in md.requires(name) or []:
            req = Requirement(line)
            wanted = any(req.marker.evaluate({**env, "extra": e}) for e in (extras or {""})) if req.marker else True
            if wanted and canonicalize_name(req.name) != key:
                todo.append((req.name, frozenset(req.extras), key))
    return found


def render(found: dict[str, tuple[str, set[str]]]) -> str:
    """The lock's text: one ``name==version`` per package, sorted, each with the packages that pull it in."""
    lines = [HEADER.format(py=".".join(map(str, sys.version_info[:2])), platform=sys.platform)]
    for name in sorted(found):
        version, parents = found[name]
        version = version.split("+")[0]  # torch 2.13.0+cpu -> 2.13.0 (a local label is matched by the public pin)
        lines.append(f"{name}=={version}\n")
        lines.append("".join(f"    # via {p}\n" for p in sorted(parents)))
    return "".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 when requirements.lock differs")
    args = parser.parse_args()
    text = render(closure())
    if args.check:
        same = LOCK.is_file() and LOCK.read_text() == text
        print("requirements.lock matches this environment" if same else "requirements.lock is out of date")
        return 0 if same else 1
    LOCK.write_text(text)
    print(f"wrote {LOCK} ({text.count('==')} packages)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
