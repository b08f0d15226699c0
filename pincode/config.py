"""Profiles: frozen config dataclasses loaded from ``pincode/profiles/<name>.toml``.

Each area of the library defines its own frozen dataclass (``SimConfig``, ``IngestConfig``,
``DatasetConfig``, ``ModelConfig``, ``TrainConfig``, ...) with a docstring under every field and a
``__post_init__`` that validates values. A profile file holds one TOML table per area
(``[simulate]``, ``[ingest]``, ``[dataset]``, ``[model]``, ``[train]``, ...); a table overrides
the dataclass defaults. :func:`load_section` builds one area's config from a profile and refuses
unknown keys, so a typo in a profile is an error rather than a silently ignored setting.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pincode.errors import ConfigError

PROFILE_DIR = Path(__file__).parent / "profiles"
PROFILES = ("demo", "bench", "paper", "production")

C = TypeVar("C")


def profile_path(profile: str | Path) -> Path:
    """Path of a profile: one of :data:`PROFILES` or a path to a TOML file."""
    candidate = Path(profile)
    if candidate.suffix == ".toml":
        if not candidate.is_file():
            raise ConfigError(f"--profile: file {candidate} does not exist")
        return candidate
    if str(profile) not in PROFILES:
        raise ConfigError(f"--profile: unknown profile {profile!r}; choose one of {', '.join(PROFILES)} or a .toml path")
    return PROFILE_DIR / f"{profile}.toml"


def load_profile(profile: str | Path, _seen: tuple[Path, ...] = ()) -> dict[str, dict[str, Any]]:
    """The raw tables of a profile file, keyed by section name.

    A top-level ``extends = "bench"`` (a profile name or a path relative to the file) starts from that
    profile's tables; each table of this file then overrides the base table key by key (nested tables
    such as ``[evaluate.learned]`` likewise).
    """
    path = profile_path(profile)
    try:
        with path.open("rb") as handle:
            doc = tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"profile {path}: invalid TOML: {exc}") from exc
    base_name = doc.pop("extends", None)
    if base_name is None:
        return doc
    if not isinstance(base_name, str):
        raise ConfigError(f"profile {path}: extends must be a profile name or a .toml path, got {base_name!r}")
    base_ref: str | Path = base_name if base_name in PROFILES else path.parent / base_name
    if profile_path(base_ref).resolve() in (*_seen, path.resolve()):
        raise ConfigError(f"profile {path}: extends {base_name!r} makes a cycle")
    return _merge(load_profile(base_ref, (*_seen, path.resolve())), doc)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def from_mapping(cls: type[C], values: dict[str, Any], where: str) -> C:
    """Build dataclass ``cls`` from ``values``, refusing unknown keys; nested dataclasses recurse.

    ``where`` names the source (``"profile demo [model]"``) in error messages.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(fields))}")
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        field_type = fields[name].type
        default = fields[name].default_factory if fields[name].default_factory is not dataclasses.MISSING else None
        if isinstance(value, dict) and default is not None and dataclasses.is_dataclass(default()):
            kwargs[name] = from_mapping(type(default()), value, f"{where}.{name}")
        elif isinstance(value, list) and "tuple" in str(field_type):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError, ConfigError) as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def load_section(profile: str | Path, section: str, cls: type[C], **overrides: Any) -> C:
    """Config ``cls`` from table ``[section]`` of ``profile``; keyword overrides that are not None win."""
    table = dict(load_profile(profile).get(section, {}))
    table.update({k: v for k, v in overrides.items() if v is not None})
    return from_mapping(cls, table, f"profile {profile} [{section}]")


def as_dict(config: Any) -> dict[str, Any]:
    """A config dataclass as plain JSON-able data (for logging the whole config with every run)."""
    return dataclasses.asdict(config)


def require(condition: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``condition`` holds (for ``__post_init__``)."""
    if not condition:
        raise ConfigError(message)
