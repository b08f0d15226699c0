"""The pose-log columns and the column mapping of a source (``[ingest] columns``, ``pincode ingest --map``).

A pose log has the canonical columns :data:`REQUIRED` (``robot_id, ts, x, y, theta``) and may have
:data:`OPTIONAL` (``v, omega``); docs/input-format.md states their types and units. A site whose
exports name them otherwise maps canonical name -> source column name, e.g.
``{"robot_id": "RobotName", "ts": "Timestamp"}``: the mapped source columns are read under their
canonical names, and a canonical name not mapped is looked for under its own name. Names are
case-sensitive. A mapping that names a column a file lacks rejects that file
(``file_missing_columns``), with the file, the mapping entry and the file's columns in the reason.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

REQUIRED = ("robot_id", "ts", "x", "y", "theta")
"""Columns every pose log has (after the mapping)."""
OPTIONAL = ("v", "omega")
"""Odometry columns a pose log may have: ``v`` [m/s], ``omega`` [rad/s]; absent: nulls."""
CANONICAL = REQUIRED + OPTIONAL


class MissingColumns(Exception):
    """A file lacks a required column, or a column its mapping names; the message says which."""


def check_mapping(mapping: Mapping[str, object]) -> dict[str, str]:
    """``mapping`` as a plain ``{canonical: source}`` dict, or ``ValueError`` naming the bad entry.

    Keys must be canonical names, values non-empty strings, and no source column may be mapped twice.
    """
    out: dict[str, str] = {}
    for key, value in mapping.items():
        if key not in CANONICAL:
            raise ValueError(f"columns: {key!r} is not a pose-log column; map one of {', '.join(CANONICAL)}")
        if not isinstance(value, str) or not value.strip():
            raise ValueError(f"columns: {key} must map to a source column name (a non-empty string), got {value!r}")
        out[key] = value.strip()
    sources = list(out.values())
    twice = sorted({s for s in sources if sources.count(s) > 1})
    if twice:
        raise ValueError(f"columns: source column(s) {', '.join(map(repr, twice))} mapped to more than one name")
    return out


def parse_map_option(text: str) -> dict[str, str]:
    """``"robot_id=RobotName,ts=Timestamp"`` -> ``{"robot_id": "RobotName", "ts": "Timestamp"}``.

    Raises ``ValueError`` naming a pair without ``=`` (column names holding ``,`` or ``=`` go in the
    profile's ``[ingest] columns`` table instead).
    """
    out: dict[str, str] = {}
    for pair in (p.strip() for p in text.split(",")):
        if not pair:
            continue
        key, sep, value = pair.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise ValueError(f"--map: expected canonical=SourceColumn pairs separated by commas, got {pair!r}")
        out[key.strip()] = value.strip()
    return check_mapping(out)


@dataclasses.dataclass(frozen=True)
class Resolved:
    """Which source columns a file is read from, and under which canonical names."""

    canonical: tuple[str, ...]
    """The canonical columns present, in :data:`CANONICAL` order."""
    source: tuple[str, ...]
    """The source column read for each of ``canonical`` (the same name where nothing is mapped)."""
    extra: tuple[str, ...]
    """Source columns that are not read (ignored with a warning)."""

    @property
    def renamed(self) -> bool:
        """Whether any column is read under another name."""
        return self.canonical != self.source


def resolve(names: list[str], mapping: Mapping[str, str], file_name: str) -> Resolved:
    """The columns of a file whose header is ``names``, under ``mapping``; :class:`MissingColumns` if any lacks.

    Args:
        names: the file's column names, in file order.
        mapping: ``{canonical: source}`` (already checked by :func:`check_mapping`).
        file_name: named in the error.
    """
    listed = ", ".join(names)
    absent = [f"{c} = {s!r}" for c, s in mapping.items() if s not in names]
    if absent:
        raise MissingColumns(
            f"{file_name}: the column mapping {'; '.join(absent)} names a column the file lacks; "
            f"its columns are {listed}"
        )
    taken = set(mapping.values())  # a name mapped to one column is not also read as itself
    source_of: dict[str, str | None] = {c: mapping.get(c, None if c in taken else c) for c in CANONICAL}
    missing = [c for c in REQUIRED if source_of[c] not in names]
    if missing:
        near = [n for n in names if n.lower() in {m.lower() for m in missing} and n not in taken]
        hint = f" (found {', '.join(near)}: names are case-sensitive)" if near else ""
        raise MissingColumns(
            f"{file_name}: missing required column(s) {', '.join(missing)}{hint}; columns are {listed}; "
            "map the file's own names with [ingest] columns or pincode ingest --map (docs/input-format.md)"
        )
    canonical = tuple(c for c in CANONICAL if source_of[c] in names)
    source = tuple(str(source_of[c]) for c in canonical)
    return Resolved(
        canonical=canonical,
        source=source,
        extra=tuple(n for n in names if n not in source),
    )
