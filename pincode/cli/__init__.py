"""The ``pincode`` command line: one lazily loaded module per subcommand.

Each subcommand lives in ``pincode/cli/<name>.py`` and exposes a click command named ``command``.
Modules are imported only when their command runs (``pincode --help`` stays fast and torch is not
loaded for ``pincode sql``). A :class:`~pincode.core.errors.PincodeError` becomes a one-line
``error: ...`` on stderr. Exit status (:data:`EXIT_DATA`, :data:`EXIT_USAGE`):

- 0: success;
- 1: a data failure (:class:`~pincode.core.errors.DataError`: an input, lake or dataset breaks a contract)
  or a gate rejection where a command reports one;
- 2: a usage error: click's (unknown option, missing argument, bad value), a
  :class:`~pincode.core.errors.ConfigError` (bad profile or option value) or another
  :class:`~pincode.core.errors.PincodeError` (an option that names something that is not there);
- 130: interrupted.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

import click

from pincode import __version__
from pincode.core.errors import DataError, PincodeError

EXIT_DATA = 1
"""Exit status of a data failure (``DataError``) or a gate rejection."""
EXIT_USAGE = 2
"""Exit status of a usage error (click's usage errors, ``ConfigError``, other ``PincodeError``)."""

#: subcommand -> (module, one-line help).
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "simulate": ("pincode.cli.simulate", "Write simulated warehouse-fleet pose logs (docs/input-format.md)."),
    "ingest": ("pincode.cli.ingest", "Ingest pose logs into the lake, validating and quarantining."),
    "sql": ("pincode.cli.sql", "Run SQL over the lake's views (read-only)."),
    "dataset": ("pincode.cli.dataset", "Build training datasets (1 Hz resampling, windows, split)."),
    "train": ("pincode.cli.train", "Train the autoencoder, the latent CDE and the curriculum stages."),
    "evaluate": ("pincode.cli.evaluate", "Evaluate a model against baselines; JSON and a report."),
    "forecast": ("pincode.cli.forecast", "Forecast robot poses from initial poses and controls or waypoints."),
    "registry": ("pincode.cli.registry", "Show and move model versions in the MLflow registry."),
    "bench": ("pincode.cli.bench", "Benchmark inference, pipeline, training and forecast latency on this machine."),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for name, (module, _) in SUBCOMMANDS.items() if importlib.util.find_spec(module) is not None]

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in SUBCOMMANDS:
            return None
        module_name, _ = SUBCOMMANDS[cmd_name]
        if importlib.util.find_spec(module_name) is None:
            return None
        return importlib.import_module(module_name).command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, SUBCOMMANDS[name][1]) for name in self.list_commands(ctx)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pincode")
def cli() -> None:
    """pincode: forecast where a warehouse fleet will move (PINCoDE), as a batch pipeline."""


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the CLI, turning user-facing errors into one line and exit status 1 (data) or 2 (usage)."""
    try:
        cli.main(args=argv, prog_name="pincode", standalone_mode=False)
    except DataError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_DATA)
    except PincodeError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_USAGE)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
