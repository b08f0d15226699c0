"""A run pinned to the profile it started with: the profile read once, its configuration passed down.

A deployment's parameter is the profile *name* (``demo``, ``production`` or a TOML path: a string a
deployment carries). The flow a run starts with reads that file once (:func:`pin`:
``Settings.load(profile).to_plain()``, plain JSON-able data) and hands the resolved configuration to
its sub-flows and tasks, which rebuild their ``Settings`` from it (:func:`settings_of`) and never read
the file again: an edit to the profile while a run is under way reaches the next run, not this one.
Cache keys hash the sections of that configuration a task depends on (``flows.caching``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Union

if TYPE_CHECKING:
    from pincode.settings import Settings

Profile = Union[str, dict[str, Any]]
"""A flow's or task's ``profile``: a profile name or TOML path, or the configuration :func:`pin` resolved."""


def pin(profile: Profile) -> dict[str, Any]:
    """The resolved configuration of ``profile`` (``Settings.to_plain()``); a resolved one as it is.

    Reads the file once (a bad profile fails here, naming it)."""
    if isinstance(profile, dict):
        return profile
    from pincode.settings import Settings

    return Settings.load(profile).to_plain()


def settings_of(profile: Profile) -> "Settings":
    """The ``Settings`` of ``profile``: rebuilt from a resolved configuration (no file read), or loaded
    from a name (a task called on its own, outside a pinned run)."""
    from pincode.settings import Settings

    return Settings.from_plain(profile) if isinstance(profile, dict) else Settings.load(profile)


def profile_name(profile: Profile) -> str:
    """The profile name or path ``profile`` was resolved from (what alerts, logs and child processes name)."""
    return str(profile["profile"]) if isinstance(profile, dict) else profile
