"""What every command of the ``pidsynth`` command line shares: the app, exit codes, error handling.

Exit codes
----------
0
    Success.
1
    The run finished but some requirement is not met (commands that check requirements).
2
    Bad input: a malformed spec, plant expression, controller string, or an
    option that does not apply. One line on stderr (for a spec,
    ``FILE:LINE:COL: field: message``), never a traceback.
3
    Internal failure (solver or bug): one line and a hint to rerun with
    ``--debug``, which prints the traceback.

JSON output
-----------
``--json`` prints one JSON document on stdout. JSON has no infinity or NaN:
an infinite value (e.g. the gain margin of a loop without phase crossover)
is the string ``"inf"`` (``"-inf"``), an undefined one is ``null``.
"""

from __future__ import annotations

import contextvars
import functools
import json
import math
import signal
import traceback
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as package_version
from types import FrameType
from typing import TYPE_CHECKING, Annotated, ParamSpec, TypeGuard, TypeVar

import typer
from rich.console import Console

from pidsynth.errors import ExpressionError, PidsynthError, SolverError, SpecError
from pidsynth.json_numbers import json_value

if TYPE_CHECKING:
    from click import ClickException

__all__ = [
    "EXIT_OK",
    "EXIT_NOT_MET",
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_TERMINATED",
    "app",
    "main",
    "handle_errors",
    "error_line",
    "format_time",
    "format_value",
    "echo_json",
    "plain_console",
]

EXIT_OK = 0
EXIT_NOT_MET = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report it
EXIT_TERMINATED = 143  # 128 + SIGTERM

P = ParamSpec("P")
R = TypeVar("R")

# set by the root callback for the command being run (typer has no public context lookup)
_DEBUG: contextvars.ContextVar[bool] = contextvars.ContextVar("pidsynth_debug", default=False)

app = typer.Typer(
    name="pidsynth",
    help="Optimization-based PID synthesis: validate specs, inspect plants, classical tuning, loop analysis.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


# ------------------------------------------------------------------------------ errors
def error_line(exc: BaseException) -> tuple[int, str]:
    """The exit code and the one-line message for an exception.

    pidsynth's ValueError family (spec, expression, plant, not-applicable
    errors) is bad input (exit 2); everything else is an internal failure (3).
    """
    if isinstance(exc, SpecError):
        return EXIT_BAD_INPUT, exc.one_line()
    if isinstance(exc, ExpressionError):
        return EXIT_BAD_INPUT, (f"pidsynth: error: {exc.message} at character {exc.position + 1} of {exc.expression!r}")
    if isinstance(exc, PidsynthError) and isinstance(exc, ValueError):
        return EXIT_BAD_INPUT, f"pidsynth: error: {_first_line(exc)}"
    if isinstance(exc, OSError) and exc.filename is not None:
        return EXIT_BAD_INPUT, f"pidsynth: error: {exc.filename}: {exc.strerror or exc}"
    if isinstance(exc, SolverError):
        # the solver could not go on (e.g. no stable start within the gain bounds): said so, not as a bug
        return EXIT_INTERNAL, f"pidsynth: solver failure: {_first_line(exc)} (rerun with --debug for the traceback)"
    kind = "" if isinstance(exc, PidsynthError) else f"{type(exc).__name__}: "
    return EXIT_INTERNAL, (f"pidsynth: internal error: {kind}{_first_line(exc)} (rerun with --debug for the traceback)")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _is_parser_error(exc: BaseException) -> TypeGuard[ClickException]:
    """A usage error of the argument parser (a click exception: it knows how to show itself)."""
    return callable(getattr(exc, "show", None)) and hasattr(exc, "exit_code")


def handle_errors(command: Callable[P, R]) -> Callable[P, R]:
    """Decorate a command: exceptions become one stderr line and exit code 2 or 3.

    With ``--debug`` the traceback is printed first.
    """

    @functools.wraps(command)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return command(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except KeyboardInterrupt as exc:  # typer would turn it into a silent exit 130
            raise typer.Exit(_interrupted(exc)) from None
        except Exception as exc:
            if _is_parser_error(exc):
                raise
            code, line = error_line(exc)
            if _DEBUG.get():
                traceback.print_exc()
            typer.echo(line, err=True)
            raise typer.Exit(code) from None

    return wrapper


def _print_version(value: bool) -> None:
    if not value:
        return

    try:
        typer.echo(f"pidsynth {package_version('pidsynth')}")
    except PackageNotFoundError:
        typer.echo("pidsynth (not installed)")
    raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    debug: Annotated[bool, typer.Option("--debug", help="Show the traceback of an internal failure.")] = False,
    version: Annotated[
        bool, typer.Option("--version", help="Print the version and exit.", is_eager=True, callback=_print_version)
    ] = False,
) -> None:
    """Optimization-based PID synthesis for coupled multi-loop plants."""
    _DEBUG.set(debug)


def format_time(seconds: float) -> str:
    """``2.5`` -> ``"2.5 s"``, ``0.02`` -> ``"20 ms"``, ``1e-4`` -> ``"100 us"``."""
    if seconds == 0 or not math.isfinite(seconds):
        return f"{seconds:g} s"
    for factor, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "us")):
        if abs(seconds) >= factor:
            return f"{seconds / factor:.6g} {unit}"
    return f"{seconds / 1e-9:.6g} ns"


def format_value(value: float | None) -> str:
    """A number for a table cell: ``-`` for None, ``undefined`` for NaN, ``inf``, else 6 significant digits."""
    if value is None:
        return "-"
    if isinstance(value, float) and math.isnan(value):
        return "undefined"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.6g}"


def echo_json(data: object) -> None:
    """Print ``data`` as one strict JSON document (infinity and NaN encoded as described above)."""
    typer.echo(json.dumps(json_value(data), indent=2, allow_nan=False))


def plain_console() -> Console:
    """A rich console for the commands' tables."""
    # no markup: names, units ("[s]") and sources must print as written
    return Console(highlight=False, soft_wrap=True, markup=False)


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every ``finally`` (temporary files) runs."""


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise _Terminated()


def _interrupted(exc: BaseException) -> int:
    terminated = isinstance(exc, _Terminated) or isinstance(exc.__cause__, _Terminated)
    what = "terminated (SIGTERM)" if terminated else "interrupted"
    typer.echo(f"pidsynth: {what}; files written by earlier runs are unchanged", err=True)
    return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED


def main(argv: list[str] | None = None) -> int:
    """Run the command line (the ``pidsynth`` console script) and return the exit code.

    SIGINT (Ctrl-C) and SIGTERM end a command with one line on stderr and exit
    code 130 or 143; outputs are only ever replaced whole (see :mod:`pidsynth.cli.run`).
    """
    try:
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:  # not the main thread: leave signals alone
        previous = None
    try:
        code = app(args=argv, prog_name="pidsynth", standalone_mode=False)
    except typer.Exit as exc:
        return int(exc.exit_code)
    except typer.Abort as exc:  # click turns KeyboardInterrupt into Abort
        return _interrupted(exc)
    except KeyboardInterrupt as exc:
        return _interrupted(exc)
    except Exception as exc:
        if not _is_parser_error(exc):
            raise
        exc.show()
        return EXIT_BAD_INPUT
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return code if isinstance(code, int) else EXIT_OK
