"""The ``farm`` command line: one click group; each command lives in its own module.

A module in this package that defines ``command`` (a click command or group) is
registered under that command's name, so adding a command is adding a module.
Modules named ``terrain_*`` hold subcommands of ``farm terrain`` (that group adds them).
"""
from __future__ import annotations

import importlib
import pkgutil
import warnings

import click

__all__ = ["main", "cli"]


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="tgs-farm")
def cli() -> None:
    """tgs-farm: terrain to finished frames for domes, stereo and panoramas, on a dask cluster."""


def _register() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith(("_", "terrain_")) or info.name in ("errors", "options"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        command = getattr(module, "command", None)
        if isinstance(command, click.Command):
            cli.add_command(command)


_register()


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    # A user's warning (a script's unknown command) is one line, not Python source.
    click.echo(f"warning: {message}", err=True)


def main() -> None:
    warnings.showwarning = _show_warning
    cli(prog_name="farm")
