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
import warnings
from pathlib import Path
from typing import Any, TypeVar

from pincode.core.errors import ConfigError

PROFILE_DIR = Path(__file__).resolve().parents[1] / "profiles"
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
        raise ConfigError(
            f"--profile: unknown profile {profile!r}; choose one of {', '.join(PROFILES)} or a .toml path"
        )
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


def from_mapping(cls: type[C], values: dict[str, Any], where: str, *, base: Any = None, file: Path | None = None) -> C:
    """Build dataclass ``cls`` from ``values``, refusing unknown keys; nested dataclasses recurse.

    A field whose default is a dataclass instance (``learned: BaselineConfig``, ``cde: Schedule``)
    is read from a sub-table (``[evaluate.learned]``, ``[train.cde]``): its keys override that
    field's default instance, not the nested class's defaults. A class may rename keys for one
    release with a classmethod ``upgrade_keys(values) -> (values, [(old, new), ...])``: each old key
    found raises a ``DeprecationWarning`` naming the new one (:func:`renamed_keys` does the moving).

    ``where`` names the source (``"profile demo [model]"``) in error messages, ``file`` the profile
    file in the unknown-key message; ``base`` is the instance whose values the keys override
    (default: ``cls``'s own defaults).
    """
    upgrade = getattr(cls, "upgrade_keys", None)
    if upgrade is not None:
        values, renamed = upgrade(values)
        for old, new in renamed:
            warnings.warn(
                f"{where}: key {old!r} is deprecated (accepted for one release): write {new}",
                DeprecationWarning,
                stacklevel=3,
            )
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(values) - set(fields))
    if unknown:
        in_file = f" (in {file})" if file is not None else ""
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}{in_file}; known: {', '.join(sorted(fields))}")
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        field_type = fields[name].type
        default = _nested_default(cls if base is None else base, fields[name])
        if isinstance(value, dict) and default is not None:
            kwargs[name] = from_mapping(type(default), value, _sub_table(where, name), base=default, file=file)
        elif isinstance(value, list) and "tuple" in str(field_type):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    try:
        return cls(**kwargs) if base is None else dataclasses.replace(base, **kwargs)
    except (TypeError, ValueError, ConfigError) as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def _nested_default(owner: Any, field: dataclasses.Field) -> Any:
    """The dataclass instance a nested field starts from (``owner``'s value or the field's default); else None."""
    if not isinstance(owner, type):
        value = getattr(owner, field.name)
    elif field.default_factory is not dataclasses.MISSING:
        value = field.default_factory()
    else:
        value = field.default
    return value if dataclasses.is_dataclass(value) and not isinstance(value, type) else None


def _sub_table(where: str, name: str) -> str:
    """``"profile demo [train]"`` -> ``"profile demo [train.cde]"`` (or ``where.name``)."""
    return f"{where[:-1]}.{name}]" if where.endswith("]") else f"{where}.{name}"


def renamed_keys(
    values: dict[str, Any], renames: dict[str, tuple[str, ...]], table: str
) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    """Move old flat keys to their new homes: ``renames`` maps an old key to dotted new keys.

    ``{"lr": 1e-3}`` with ``{"lr": ("cde.lr",)}`` becomes ``{"cde": {"lr": 1e-3}}``; a new key given
    as well wins over the old one. Returns the new mapping and ``(old, "[table.cde] lr")`` pairs
    for the warnings (``table``: the section's name, e.g. ``"train"``).
    """
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in values.items() if k not in renames}
    moved: list[tuple[str, str]] = []
    for old in (k for k in values if k in renames):
        for new in renames[old]:
            *parents, leaf = new.split(".")
            target = out
            for parent in parents:
                target = target.setdefault(parent, {})
            target.setdefault(leaf, values[old])
        moved.append((old, " and ".join(_toml_name(table, new) for new in renames[old])))
    return out, moved


def _toml_name(table: str, dotted: str) -> str:
    *parents, leaf = dotted.split(".")
    return f"[{'.'.join((table, *parents))}] {leaf}"


def load_section(profile: str | Path, section: str, cls: type[C], **overrides: Any) -> C:
    """Config ``cls`` from table ``[section]`` of ``profile``; keyword overrides that are not None win.

    An override for a nested config is a mapping (``cde={"max_steps": 5}``): it overrides the
    sub-table key by key, and its None values are ignored too.
    """
    return section_of(load_profile(profile), profile, section, cls, **overrides)


def section_of(tables: dict[str, Any], profile: str | Path, section: str, cls: type[C], **overrides: Any) -> C:
    """:func:`load_section` on the tables a profile was already read into (:func:`load_profile`), so that
    several sections are built from one read of the file."""
    table = _merge(dict(tables.get(section, {})), _without_none(overrides))
    return from_mapping(cls, table, f"profile {profile} [{section}]", file=profile_path(profile))


def _without_none(values: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, dict):
            value = _without_none(value)
            if not value:
                continue
        if value is not None:
            out[key] = value
    return out


def as_dict(config: Any) -> dict[str, Any]:
    """A config dataclass as plain JSON-able data (for logging the whole config with every run)."""
    return dataclasses.asdict(config)


def require(condition: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``condition`` holds (for ``__post_init__``)."""
    if not condition:
        raise ConfigError(message)


def require_at_least(config: Any, low: float, *names: str, unit: str = "") -> None:
    """``require(config.<name> >= low)`` for each of ``names``: ``"epochs: must be >= 1, got 0"``."""
    for name in names:
        value = getattr(config, name)
        require(value >= low, f"{name}: must be >= {low}{unit}, got {value}")


def require_positive(config: Any, *names: str, unit: str = "") -> None:
    """``require(config.<name> > 0)`` for each of ``names``: ``"lr: must be > 0, got 0"``."""
    for name in names:
        value = getattr(config, name)
        require(value > 0, f"{name}: must be > 0{unit}, got {value}")


def require_one_of(config: Any, name: str, choices: tuple[str, ...]) -> None:
    """``require(config.<name> in choices)``: ``"precision: 'fp16' is not one of fp32, bf16"``."""
    value = getattr(config, name)
    require(value in choices, f"{name}: {value!r} is not one of {', '.join(choices)}")
