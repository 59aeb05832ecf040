"""The ``hqp`` command line."""

from __future__ import annotations

import sys

import click

from . import __version__


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hqp")
def main() -> None:
    """Task-priority control of robots: hierarchical QPs, the paper's NSB as their equality case."""


@main.command()
@click.option(
    "--out",
    default="demo.png",
    show_default=True,
    type=click.Path(dir_okay=False),
    help="Where to write the figure (PNG).",
)
@click.option(
    "--duration", default=20.0, show_default=True, type=click.FloatRange(min=0.05), help="Simulated time [s]."
)
def demo(out: str, duration: float) -> None:
    """Run the paper's case study 5.1 (move to goal past an obstacle) under nsb and hqp, and plot it."""
    from .demo import GOAL, SAFE, plot, simulate

    runs = [simulate(method, duration) for method in ("nsb", "hqp")]
    click.echo(f"goal {GOAL.tolist()} m, safe distance {SAFE} m, {duration:g} s at 50 ms")
    for run in runs:
        click.echo(
            f"  {run.method:<4} final error {1000 * run.final_error:7.3f} mm   "
            f"min clearance {100 * run.min_clearance:6.3f} cm   "
            f"obstacle task active/binding {run.active.sum() * 0.05:5.2f} s"
        )
    plot(runs, out)
    click.echo(f"figure written to {out}")


@main.command()
@click.option("--repeat", default=15, show_default=True, type=click.IntRange(min=3), help="Timed batches.")
@click.option("--number", default=200, show_default=True, type=click.IntRange(min=1), help="Calls per batch.")
@click.option("--solver", "solvers", multiple=True, help="Only these back-ends (repeatable).")
def overhead(repeat: int, number: int, solvers: tuple[str, ...]) -> None:
    """Time hqp.solve against the bare computation it wraps, on the paper's 2-variable case."""
    import warnings

    from .bench.overhead import format_report, run
    from .errors import HQPError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # qpsolvers' sparse-conversion notices
        try:
            rows = run(repeat=repeat, number=number, solvers=list(solvers) or None)
        except HQPError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(2)
    click.echo(format_report(rows))


if __name__ == "__main__":  # pragma: no cover
    main()
