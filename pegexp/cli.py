"""The command line: ``pegexp run``, ``pegexp report``, ``pegexp tune-haptics sweep``.

A thin layer: read and validate input, call the library, render with rich.
Bad input ends with one plain line on stderr and exit code 2.
"""

from __future__ import annotations

import sys

import click

from pegexp import __version__


def fail(message: str) -> None:
    """One plain line on stderr, exit code 2."""
    click.echo(f"pegexp: error: {message}", err=True)
    sys.exit(2)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pegexp")
def main() -> None:
    """Simulated reproduction of Owan, Garbini & Devasia's uncertainty-based shared control."""


@main.command()
@click.argument("protocol", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), help="results folder")
@click.option("--workers", type=int, default=None, help="worker processes (default: all cores)")
@click.option("--fresh", is_flag=True, help="discard an existing results folder")
def run(protocol: str, out_dir: str | None, workers: int | None, fresh: bool) -> None:
    """Run every trial of PROTOCOL (TOML), resuming what is already done."""
    fail("'run' is not built yet (issue 5)")


@main.command()
@click.argument("results_dir", required=False, type=click.Path(file_okay=False))
def report(results_dir: str | None) -> None:
    """Tables and figures from a results folder (default: the newest under results/)."""
    fail("'report' is not built yet (issue 5)")


@main.group("tune-haptics")
def tune_haptics() -> None:
    """The haptic-gain study of Sec. IV-D (Fig. 8)."""


@tune_haptics.command()
@click.argument("protocol", required=False, type=click.Path(dir_okay=False))
def sweep(protocol: str | None) -> None:
    """Settling time against stiffness and time constant, with and without goal error."""
    fail("'tune-haptics sweep' is not built yet (issue 6)")
