"""``--json FILE``, the same on every command with JSON output: ``-`` is stdout (the JSON alone there).

:func:`json_option` declares it; :func:`emit` writes the document to the file (atomically, folders
made) and prints the command's text, or, for ``-``, prints only the JSON so that stdout parses.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import click

from pincode.core.atomic import write_text_atomic


def json_option(what: str = "the result") -> Callable:
    """The ``--json FILE`` option (parameter ``json_path``); ``what`` names the document in the help."""
    return click.option(
        "--json",
        "json_path",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        metavar="FILE",
        help=f"Write {what} as JSON to FILE ('-' for stdout, the JSON alone).",
    )


def to_stdout(json_path: Path | None) -> bool:
    """True when ``--json -`` asks for the JSON on stdout."""
    return json_path is not None and str(json_path) == "-"


def write_json_text(body: str, json_path: Path) -> None:
    """Write JSON text already formatted to ``json_path`` (stdout for ``-``)."""
    if to_stdout(json_path):
        click.echo(body)
        return
    json_path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(json_path, body + "\n")


def emit(doc: Any, json_path: Path | None, text: str | None = None, indent: int = 2) -> None:
    """Print ``text`` (unless ``--json -``) and write ``doc`` to ``json_path`` (stdout for ``-``)."""
    body = json.dumps(doc, indent=indent, default=str)
    if to_stdout(json_path):
        click.echo(body)
        return
    if text:
        click.echo(text)
    if json_path is not None:
        write_json_text(body, json_path)
