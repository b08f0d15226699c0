"""Lazy public names for a package ``__init__``: listed once, imported on first use.

Every package of pincode exposes its public API the same way::

    _EXPORTS = {"open_dataset": "pincode.data.loader", ...}   # name -> defining module
    __all__ = sorted(_EXPORTS)
    __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

so ``from pincode.data import open_dataset`` works and ``import pincode.data`` loads neither torch
nor DuckDB (no work at import time); the submodule is imported when a name is first asked for.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable, Mapping


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package`` whose public ``exports`` map each name to its module."""

    def __getattr__(name: str) -> Any:
        if name in exports:
            return getattr(importlib.import_module(exports[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__
