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


def _parse_workers(text: str | None) -> int | None:
    if text is None:
        return None
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        fail(f"--workers: expected a positive integer, got {text!r}")
    return value


def _counts_text(progress) -> str:
    return "  ".join(
        f"{c} {done}/{total} ({ok} ok)" for c, (done, ok, total) in progress.by_condition.items()
    )


class _PlainProgress:
    """One line per finished trial, for logs and pipes."""

    def __call__(self, p) -> None:
        if p.last is None:
            click.echo(f"{p.total} trials, {p.done} already done")
            return
        r = p.last
        time_text = (
            f" in {r['completion_time_s']:.2f} s" if r["success"] and r["completion_time_s"] else ""
        )
        width = len(str(p.total))
        click.echo(
            f"[{p.done:>{width}}/{p.total}] trial {r['trial']} {r['condition']} "
            f"dx={r['offset_x_mm']:g} mm dz={r['offset_z_mm']:+.1f} mm run {r['repetition']}: "
            f"{r['outcome']}{time_text} | {_counts_text(p)}"
        )

    def close(self) -> None:
        pass


class _RichProgress:
    """A bar with ETA and live success counts per condition.

    Refreshed from the callback only (no refresh thread), so the process pool
    never forks while another thread holds a lock.
    """

    def __init__(self, console) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(
            TextColumn("trials"),
            BarColumn(bar_width=24),
            MofNCompleteColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
            TextColumn("{task.fields[counts]}"),
            console=console,
            auto_refresh=False,
        )
        self._task = None

    def __call__(self, p) -> None:
        if self._task is None:
            self._progress.start()
            self._task = self._progress.add_task(
                "trials", total=p.total, completed=p.done, counts=_counts_text(p)
            )
        else:
            self._progress.update(self._task, completed=p.done, counts=_counts_text(p))
        self._progress.refresh()

    def close(self) -> None:
        self._progress.stop()


def _summary_lines(summary) -> list[str]:
    import math

    lines = [f"{summary.out_dir}: {summary.done} of {summary.total} trials done"]
    width = max(len("condition"), *(len(c.condition) for c in summary.conditions))
    lines.append(f"  {'condition':<{width}}  {'done':>9}  {'success':>9}  mean time")
    for c in summary.conditions:
        mean = "-" if math.isnan(c.mean_completion_time_s) else f"{c.mean_completion_time_s:.2f} s"
        lines.append(
            f"  {c.condition:<{width}}  {f'{c.done}/{c.total}':>9}  "
            f"{f'{c.successes}/{c.done}':>9}  {mean}"
        )
    return lines


@main.command()
@click.argument("protocol")
@click.option("--out", "out_dir", help="results folder (default: results/<protocol name>/)")
@click.option("--workers", default=None, help="worker processes (default: all cores)")
@click.option("--fresh", is_flag=True, help="discard an existing results folder")
def run(protocol: str, out_dir: str | None, workers: str | None, fresh: bool) -> None:
    """Run every trial of PROTOCOL (TOML), resuming what is already done."""
    import shlex
    import traceback

    from rich.console import Console

    from pegexp.experiment.runner import (
        JobFailed,
        ResultsDirError,
        prepare_out_dir,
        run_protocol,
    )
    from pegexp.experiment.schema import ProtocolError, load_protocol

    # Everything is checked before anything is written.
    try:
        proto = load_protocol(protocol)
    except ProtocolError as err:
        fail(str(err))
    n_workers = _parse_workers(workers)
    try:
        path = prepare_out_dir(proto, out_dir, fresh=fresh)
    except ResultsDirError as err:
        fail(str(err))

    console = Console()
    show = _RichProgress(console) if console.is_terminal else _PlainProgress()
    try:
        summary = run_protocol(
            proto,
            path,
            workers=n_workers,
            fresh=fresh,
            progress=show,
            protocol_file=protocol,
        )
    except JobFailed as err:
        show.close()
        click.echo(
            f"pegexp: error: trial {err.job.index} failed ({err}); "
            f"finished trials are kept in {path}",
            err=True,
        )
        if err.__cause__ is not None:
            traceback.print_exception(err.__cause__, file=sys.stderr)
        sys.exit(1)
    show.close()
    for line in _summary_lines(summary):
        click.echo(line)
    again = ["pegexp", "run", protocol, "--out", str(path)]
    if workers is not None:
        again += ["--workers", workers]
    if summary.interrupted:
        click.echo(
            f"interrupted: the {summary.done} finished trials are kept; "
            f"to continue, run: {shlex.join(again)}"
        )
        sys.exit(130)
    click.echo(f"next: pegexp report {shlex.quote(str(path))}")


@main.command()
@click.argument("results_dir", required=False, type=click.Path(file_okay=False))
def report(results_dir: str | None) -> None:
    """Tables and figures from a results folder (default: the newest under results/)."""
    import math
    from pathlib import Path

    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    from pegexp.report import ReportError, build_report, newest_results_dir

    try:
        folder = Path(results_dir) if results_dir else newest_results_dir(Path("results"))
        result = build_report(folder)
    except ReportError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"cannot write the report: {exc}")
    console = Console(highlight=False)
    summary = Table(title=Text(f"{result.results_dir}: per condition and offset"))
    for column in ("condition", "Δ_ex (mm)", "inserted", "95 % Wilson", "time (s)"):
        summary.add_column(column, justify="left" if column == "condition" else "right")
    for row in result.summary.itertuples(index=False):
        time_s = "—" if math.isnan(row.time_mean_s) else f"{row.time_mean_s:.2f}"
        if not math.isnan(row.time_std_s):
            time_s += f" ± {row.time_std_s:.2f}"
        summary.add_row(
            Text(str(row.condition)),
            f"{row.offset_x_mm:g}",
            f"{row.successes}/{row.n} ({row.success_rate:.0%})",
            f"{row.ci_low:.2f}–{row.ci_high:.2f}",
            time_s,
        )
    console.print(summary)
    frame = result.table3
    table3 = Table(title="Table III: simulated (paper's value)")
    table3.add_column("condition")
    for quantity, units in zip(frame["quantity"], frame["units"], strict=True):
        table3.add_column(Text(f"{quantity} ({units})" if units else quantity), justify="right")
    for column in frame.columns:
        if column.endswith(" (sim)"):
            condition = column.removesuffix(" (sim)")
            paper = frame[f"{condition} (paper)"]
            cells = [f"{sim} ({ref})" for sim, ref in zip(frame[column], paper, strict=True)]
            table3.add_row(Text(condition), *map(Text, cells))
    console.print(table3)
    console.print("Wrote:")
    for path in result.files:
        console.print(Text(f"  {path}"))
    for skipped in result.skipped:
        console.print(Text(f"Skipped {skipped.name}: {skipped.reason}"))


@main.group("tune-haptics")
def tune_haptics() -> None:
    """The haptic-gain study of Sec. IV-D (Fig. 8)."""


@tune_haptics.command()
@click.argument("protocol", required=False, type=click.Path(dir_okay=False))
def sweep(protocol: str | None) -> None:
    """Settling time against stiffness and time constant, with and without goal error."""
    fail("'tune-haptics sweep' is not built yet (issue 6)")
