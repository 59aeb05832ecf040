"""The ``hqp`` command's entry point: the CLI, or a clear message when its extra is not installed.

The engine (``import hqp``) needs numpy, scipy and a QP back-end only; the command
reads mission files and draws figures, which take the ``missions`` extra.
"""

from __future__ import annotations

import importlib.util
import sys

#: what the command imports beyond the engine (the ``missions`` extra)
MISSIONS_EXTRA = ("click", "yaml", "pydantic", "matplotlib")


def missing_extra() -> str | None:
    """The first package of the ``missions`` extra that cannot be imported (found without importing it)."""
    for name in MISSIONS_EXTRA:
        if name in sys.modules:
            if sys.modules[name] is None:  # blocked
                return name
        elif importlib.util.find_spec(name) is None:
            return name
    return None


def main() -> None:
    """Run the CLI; without the ``missions`` extra, say what to install and exit with 2."""
    name = missing_extra()
    if name is not None:
        sys.stderr.write(
            f"error: the hqp command needs the 'missions' extra ({name} is not installed): "
            "pip install 'hqp-control[missions]'\n"
        )
        sys.exit(2)
    from . import stopping

    # every stop signal, wherever it lands (start-up and its imports included), says so and
    # exits with 128 + its number; click's own handling would turn a Ctrl-C into "Aborted!", exit 1
    try:
        with stopping.immediate():
            import click

            from .cli import main as cli

            stopping.check()  # a stop an import swallowed
            try:
                code = cli.main(prog_name="hqp", standalone_mode=False)
            except click.exceptions.Abort as exc:  # click's wrapper of a KeyboardInterrupt (or of a prompt's EOF)
                cause = exc.__cause__ or exc.__context__
                raise (cause if isinstance(cause, KeyboardInterrupt) else KeyboardInterrupt()) from None
            except click.ClickException as exc:  # a usage error: click's message, its status (2)
                exc.show()
                sys.exit(exc.exit_code)
    except KeyboardInterrupt as exc:
        stop = stopping.stopped_by(exc)
        sys.stderr.write(f"{stop.reason}\n")
        sys.exit(stop.exit_code)
    except ImportError as exc:  # a stop inside a native module's import (stopping.stop_behind)
        behind = stopping.stop_behind(exc)
        if behind is None:
            raise
        stop = stopping.stopped_by(behind)
        sys.stderr.write(f"{stop.reason}\n")
        sys.exit(stop.exit_code)
    sys.exit(code if isinstance(code, int) else 0)
