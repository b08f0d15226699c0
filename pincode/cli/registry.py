"""``pincode registry status | promote VERSION | rollback``: the MLflow registry for people.

``status`` lists the versions of the profile's model (``[tracking] model_name``;
``--model`` wins) with their aliases, ADE at the gated
horizon, the unicycle's ADE on the same windows, the dataset and the gate verdict with its reason.
``promote`` and ``rollback`` move ``champion`` by hand and record why (tags ``alias.reason``,
``alias.by``). The tracking server comes from ``--tracking-uri`` or ``$MLFLOW_TRACKING_URI``.
"""

from __future__ import annotations

import getpass
from pathlib import Path

import click

from pincode.cli.json_out import emit, json_option, to_stdout


def _tracker(tracking_uri: str | None, model: str | None, profile: str = "demo"):
    """The registry client of ``profile``'s ``[tracking]`` (its ``model_name``), ``--model`` and
    ``--tracking-uri`` winning over it."""
    import dataclasses

    from pincode.registry.tracking import Tracker
    from pincode.settings import Settings

    config = Settings.load(profile).tracking
    changes = {"tracking_uri": tracking_uri} if tracking_uri else {}
    if model:
        changes["model_name"] = model
    return Tracker(dataclasses.replace(config, **changes))


_uri = click.option(
    "--tracking-uri", envvar="MLFLOW_TRACKING_URI", help="MLflow tracking URI [env MLFLOW_TRACKING_URI]."
)
_model = click.option(
    "--model", default=None, help="Registered model name [default: the profile's [tracking] model_name]."
)
_profile = click.option(
    "--profile",
    default="demo",
    show_default=True,
    help="Profile whose [tracking] names the model (demo: pincode-forecaster-demo, production: pincode-forecaster).",
)


@click.group(name="registry")
def command() -> None:
    """Show and move model versions in the MLflow registry (aliases champion/challenger/previous-champion)."""


@command.command()
@_uri
@_model
@click.option("--horizon", "horizon_s", default=60, show_default=True, help="Horizon [s] whose ADE is shown.")
@_profile
@json_option("the versions")
def status(tracking_uri: str | None, model: str | None, horizon_s: int, profile: str, json_path: Path | None) -> None:
    """List versions (newest first) with aliases, ADEs, dataset and gate verdict."""
    tracker = _tracker(tracking_uri, model, profile)
    versions = tracker.versions()
    rows = [
        {
            "version": v.version,
            "aliases": list(v.aliases),
            f"ade_m_{horizon_s}s": v.ade(horizon_s),
            f"unicycle_ade_m_{horizon_s}s": _float(v.tags.get(f"unicycle_ade_m.{horizon_s}s")),
            "dataset_id": v.tags.get("dataset_id"),
            "git_commit": v.tags.get("git_commit"),
            "verdict": v.tags.get("gate.verdict"),
            "reason": v.tags.get("alias.reason") or v.tags.get("gate.reason"),
            "run_id": v.run_id,
        }
        for v in versions
    ]
    if json_path is not None:
        emit({"model": tracker.config.model_name, "aliases": tracker.aliases(), "versions": rows}, json_path)
        if to_stdout(json_path):
            return
    click.echo(
        f"{tracker.config.model_name} at {tracker.uri}: {len(rows)} version(s); aliases {tracker.aliases() or 'none'}"
    )
    if not rows:
        return
    click.echo(
        f"{'ver':>4}  {'aliases':<28} {'ADE@' + str(horizon_s) + 's':>9} {'unicycle':>9}  "
        f"{'dataset':<14} {'verdict':<8} reason"
    )
    for r in rows:
        ade, uni = r[f"ade_m_{horizon_s}s"], r[f"unicycle_ade_m_{horizon_s}s"]
        click.echo(
            f"{r['version']:>4}  {','.join(r['aliases']) or '-':<28} {_fmt(ade):>9} {_fmt(uni):>9}  "
            f"{(r['dataset_id'] or '-')[:14]:<14} {r['verdict'] or '-':<8} {r['reason'] or ''}"
        )


@command.command()
@_uri
@_model
@_profile
@click.argument("version")
@click.option("--reason", required=True, help="Why (stored as tag alias.reason on the version).")
def promote(tracking_uri: str | None, model: str | None, profile: str, version: str, reason: str) -> None:
    """Point champion at VERSION by hand; the old champion becomes previous-champion."""
    tracker = _tracker(tracking_uri, model, profile)
    old = tracker.promote(version, reason, by=_who())
    click.echo(
        f"champion: v{version} (was {('v' + old) if old else 'none'}); "
        f"previous-champion: {('v' + old) if old and old != version else 'unchanged'}"
    )


@command.command()
@_uri
@_model
@_profile
@click.option("--reason", required=True, help="Why (stored as tag alias.reason on the restored version).")
def rollback(tracking_uri: str | None, model: str | None, profile: str, reason: str) -> None:
    """Swap champion and previous-champion (a second rollback undoes the first)."""
    tracker = _tracker(tracking_uri, model, profile)
    new, old = tracker.rollback(reason, by=_who())
    click.echo(f"champion: v{new} (was v{old}); previous-champion: v{old}")


def _who() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):
        return "unknown"


def _float(value: str | None) -> float | None:
    try:
        return float(value) if value not in (None, "") else None
    except ValueError:
        return None


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"
