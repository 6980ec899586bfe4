"""The ``pidsynth`` command line.

Commands: ``validate`` (check a spec), ``plant`` (the plant a spec describes),
``tune`` (a classical rule on a plant expression) and ``analyze`` (margins,
poles and step metrics of a loop). ``pidsynth --help`` lists them all.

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
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from pidsynth.errors import ExpressionError, PidsynthError, SolverError, SpecError
from pidsynth.synthesis.pid import PIDGains

__all__ = [
    "EXIT_OK", "EXIT_NOT_MET", "EXIT_BAD_INPUT", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_TERMINATED",
    "app", "main", "handle_errors", "error_line", "parse_controller", "format_time",
]

EXIT_OK = 0
EXIT_NOT_MET = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3

F = TypeVar("F", bound=Callable[..., Any])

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
        return EXIT_BAD_INPUT, (f"pidsynth: error: {exc.message} at character {exc.position + 1} "
                                f"of {exc.expression!r}")
    if isinstance(exc, PidsynthError) and isinstance(exc, ValueError):
        return EXIT_BAD_INPUT, f"pidsynth: error: {_first_line(exc)}"
    if isinstance(exc, OSError) and exc.filename is not None:
        return EXIT_BAD_INPUT, f"pidsynth: error: {exc.filename}: {exc.strerror or exc}"
    if isinstance(exc, SolverError):
        # the solver could not go on (e.g. no stable start within the gain bounds): said so, not as a bug
        return EXIT_INTERNAL, f"pidsynth: solver failure: {_first_line(exc)} (rerun with --debug for the traceback)"
    kind = "" if isinstance(exc, PidsynthError) else f"{type(exc).__name__}: "
    return EXIT_INTERNAL, (f"pidsynth: internal error: {kind}{_first_line(exc)} "
                           "(rerun with --debug for the traceback)")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _is_parser_error(exc: BaseException) -> bool:
    """A usage error of the argument parser (it knows how to show itself)."""
    return callable(getattr(exc, "show", None)) and hasattr(exc, "exit_code")


def handle_errors(command: F) -> F:
    """Decorate a command: exceptions become one stderr line and exit code 2 or 3.

    With ``--debug`` the traceback is printed first.
    """
    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except KeyboardInterrupt as exc:  # typer would turn it into a silent exit 130
            raise typer.Exit(_interrupted(exc)) from None
        except Exception as exc:  # noqa: BLE001 -- the command line's last line of defence
            if _is_parser_error(exc):
                raise
            code, line = error_line(exc)
            if _DEBUG.get():
                traceback.print_exc()
            typer.echo(line, err=True)
            raise typer.Exit(code) from None

    return wrapper  # type: ignore[return-value]


def _print_version(value: bool) -> None:
    if not value:
        return
    from importlib.metadata import PackageNotFoundError, version as package_version

    try:
        typer.echo(f"pidsynth {package_version('pidsynth')}")
    except PackageNotFoundError:
        typer.echo("pidsynth (not installed)")
    raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    debug: Annotated[bool, typer.Option("--debug", help="Show the traceback of an internal failure.")] = False,
    version: Annotated[bool, typer.Option("--version", help="Print the version and exit.", is_eager=True,
                                          callback=_print_version)] = False,
) -> None:
    """Optimization-based PID synthesis for coupled multi-loop plants."""
    _DEBUG.set(debug)


# ------------------------------------------------------------------------------ helpers
def format_time(seconds: float) -> str:
    """``2.5`` -> ``"2.5 s"``, ``0.02`` -> ``"20 ms"``, ``1e-4`` -> ``"100 us"``."""
    if seconds == 0 or not math.isfinite(seconds):
        return f"{seconds:g} s"
    for factor, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "us")):
        if abs(seconds) >= factor:
            return f"{seconds / factor:.6g} {unit}"
    return f"{seconds / 1e-9:.6g} ns"


def _echo_json(data: Any) -> None:
    from pidsynth.loop_analysis import json_value

    typer.echo(json.dumps(json_value(data), indent=2, allow_nan=False))


def _console() -> Any:
    from rich.console import Console

    # no markup: names, units ("[s]") and sources must print as written
    return Console(highlight=False, soft_wrap=True, markup=False)


def _number(value: float | None) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isnan(value):
        return "undefined"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.6g}"


def _parse_time(value: str | None, option: str) -> float | None:
    from pidsynth.errors import NotApplicableError
    from pidsynth.units import parse_quantity

    if value is None:
        return None
    try:
        seconds = parse_quantity(value.strip(), "time")
    except ValueError as exc:
        raise NotApplicableError(f"{option}: {exc}") from None
    if not seconds > 0:
        raise NotApplicableError(f"{option}: expected a positive time, found {value!r}")
    return seconds


def _parse_plant(text: str) -> Any:
    from pidsynth.plant.expression import parse_plant

    return parse_plant(text)


# ------------------------------------------------------------------------------ controller strings
_CONTROLLER_KEYS = ("kp", "ki", "kd", "tf", "ti", "td", "n", "b", "c")
_TIME_KEYS = ("tf", "ti", "td")


def parse_controller(text: str) -> PIDGains:
    """Parse ``"pid:kp=3,ki=7.5,kd=0.3,tf=0.01"`` into :class:`PIDGains`.

    The structure (``p``, ``pi``, ``pd``, ``pid``) comes first. Keys: ``kp``;
    ``ki`` or ``ti`` (integral time); ``kd`` or ``td`` (derivative time);
    ``tf`` or ``n`` (derivative filter ``tf = td/n``, default ``n = 10``);
    setpoint weights ``b``, ``c``. Times may carry a unit (``ti=400 ms``).
    Every term of the structure must be given, and only those.

    Raises
    ------
    ExpressionError
        With the position of the offending character.
    """
    from pidsynth.units import parse_quantity

    def fail(message: str, position: int) -> ExpressionError:
        return ExpressionError(message, expression=text, position=max(0, min(position, len(text))))

    head, colon, body = text.partition(":")
    structure = head.strip().lower()
    if not colon or structure not in ("p", "pi", "pd", "pid"):
        raise fail(f"expected a controller such as 'pid:kp=1,ki=2,kd=0.1' (structure p, pi, pd or pid first), "
                   f"found {head.strip()!r}", 0)
    values: dict[str, float] = {}
    offset = len(head) + 1
    for item in body.split(","):
        start = offset + len(item) - len(item.lstrip())
        offset += len(item) + 1
        if not item.strip():
            raise fail("expected key=value, found nothing", start)
        key, equals, raw = item.partition("=")
        key = key.strip().lower()
        if not equals:
            raise fail(f"expected key=value, found {item.strip()!r}", start)
        if key not in _CONTROLLER_KEYS:
            from pidsynth.spec import did_you_mean

            hint = did_you_mean(key, _CONTROLLER_KEYS) or f"; keys are {', '.join(_CONTROLLER_KEYS)}"
            raise fail(f"unknown key {key!r}{hint}", start)
        if key in values:
            raise fail(f"{key} is given twice", start)
        value_at = start + len(item.strip()) - len(raw.strip()) if raw.strip() else start + len(item.strip())
        try:
            number = parse_quantity(raw.strip(), "time" if key in _TIME_KEYS else "ratio")
        except ValueError as exc:
            raise fail(f"{key}: {exc}", value_at) from None
        values[key] = number
    position = {key: text.find(key) for key in values}

    def forbid(keys: tuple[str, ...], why: str) -> None:
        for key in keys:
            if key in values:
                raise fail(f"a {structure!r} controller {why}; use 'pid:' or remove {key}", position[key])

    for a, b in (("ki", "ti"), ("kd", "td"), ("tf", "n")):
        if a in values and b in values:
            raise fail(f"give {a} or {b}, not both", position[b])
    if "kp" not in values:
        raise fail("kp is required", len(text))
    if "i" not in structure:
        forbid(("ki", "ti"), "has no integral term")
    elif "ki" not in values and "ti" not in values:
        raise fail(f"a {structure!r} controller needs ki or ti", len(text))
    if "d" not in structure:
        forbid(("kd", "td", "tf", "n"), "has no derivative term")
    elif "kd" not in values and "td" not in values:
        raise fail(f"a {structure!r} controller needs kd or td", len(text))
    for key, low in (("ti", 0.0), ("n", 0.0)):
        if key in values and not values[key] > low:
            raise fail(f"{key} must be > 0, found {values[key]:g}", position[key])
    for key in ("td", "tf"):
        if key in values and values[key] < 0:
            raise fail(f"{key} must be >= 0, found {values[key]:g}", position[key])
    kp = values["kp"]
    ki = values.get("ki", kp / values["ti"] if "ti" in values else 0.0)
    kd = values.get("kd", kp * values["td"] if "td" in values else 0.0)
    tf = values.get("tf")
    if tf is None and kd:
        if kp == 0:
            raise fail("with kp = 0 the filter tf = td/n is undefined; give tf", len(text))
        tf = abs(kd / kp) / values.get("n", 10.0)
    return PIDGains(kp=kp, ki=ki, kd=kd, tf=tf or 0.0, b=values.get("b", 1.0), c=values.get("c", 1.0))


# ------------------------------------------------------------------------------ validate
@app.command()
@handle_errors
def validate(spec: Annotated[Path, typer.Argument(help="The YAML spec file.", show_default=False, metavar="SPEC")]) -> None:
    """Check a spec (schema, plant, names); print a summary or the first error."""
    from pidsynth.spec import load_spec, resolve

    resolved = resolve(load_spec(spec))
    plant = resolved.plant
    parts = [f"{plant.ninputs} input{'s' if plant.ninputs != 1 else ''}",
             f"{plant.noutputs} output{'s' if plant.noutputs != 1 else ''}",
             f"{plant.nstates} state{'s' if plant.nstates != 1 else ''}"]
    if plant.has_delay:
        parts.append("dead time")
    counts = [f"{len(resolved.loops)} loop{'s' if len(resolved.loops) != 1 else ''}",
              f"{len(resolved.scenarios)} scenario{'s' if len(resolved.scenarios) != 1 else ''}",
              f"{len(resolved.requirements)} requirement{'s' if len(resolved.requirements) != 1 else ''}"]
    timing = (f"sample time {format_time(resolved.sample_time)}" if resolved.sample_time is not None
              else "continuous-time design")
    typer.echo(f"{spec}: ok (plant: {', '.join(parts)}; {', '.join(counts)}; {timing})")


# ------------------------------------------------------------------------------ plant
@app.command("plant")
@handle_errors
def plant_command(
    spec: Annotated[Path, typer.Argument(help="The YAML spec file.", show_default=False, metavar="SPEC")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
) -> None:
    """Show the plant of a spec: state-space matrices, signals, units, delays."""
    from pidsynth.spec import build_plant, load_spec

    loaded = load_spec(spec)
    plant = build_plant(loaded)
    data = {
        "name": plant.name,
        "A": plant.A.tolist(), "B": plant.B.tolist(), "C": plant.C.tolist(), "D": plant.D.tolist(),
        "states": plant.nstates,
        "inputs": list(plant.input_names), "outputs": list(plant.output_names),
        "input_units": list(plant.input_units), "output_units": list(plant.output_units),
        "input_delay": list(plant.input_delay), "output_delay": list(plant.output_delay),
        "delay_model": plant.delay_model,
        "sample_time": loaded.sample_time,
    }
    if as_json:
        _echo_json(data)
        return
    import numpy as np
    from rich.table import Table

    console = _console()
    console.print(f"{plant.name}: {plant.ninputs} inputs, {plant.noutputs} outputs, "
                  f"{plant.nstates} states; delays {plant.delay_model}; "
                  + (f"sample time {format_time(loaded.sample_time)}" if loaded.sample_time else "continuous design"))
    table = Table("signal", "name", "unit", "dead time")
    for name, unit, delay in zip(plant.input_names, plant.input_units, plant.input_delay):
        table.add_row("input", name, unit or "-", format_time(delay))
    for name, unit, delay in zip(plant.output_names, plant.output_units, plant.output_delay):
        table.add_row("output", name, unit or "-", format_time(delay))
    console.print(table)
    with np.printoptions(precision=6, suppress=False, linewidth=120):
        for key in ("A", "B", "C", "D"):
            console.print(f"{key} =\n{np.array2string(getattr(plant, key))}")


# ------------------------------------------------------------------------------ tune
@app.command()
@handle_errors
def tune(
    plant: Annotated[str, typer.Argument(help="A plant expression, e.g. '2*exp(-0.2*s)/(s+1)', or an FOPDT "
                                              "triple 'fopdt:K=2,T=1,L=0.2'.", show_default=False,
                                         metavar="PLANT")],
    rule: Annotated[str, typer.Option("--rule", help="Rule id, e.g. zn-step, zn-ultimate, cohen-coon, simc, imc.",
                                      show_default=False)],
    structure: Annotated[str, typer.Option(help="Controller structure: p, pi, pd or pid.")] = "pid",
    variant: Annotated[str | None, typer.Option(help="A published variant of the rule (default: the rule's own).",
                                                show_default=False)] = None,
    filter_ratio: Annotated[float, typer.Option(help="Derivative filter ratio N (tf = td/N).")] = 10.0,
    zeta: Annotated[float | None, typer.Option(help="Damping ratio (rootlocus).", show_default=False)] = None,
    overshoot: Annotated[float | None, typer.Option(help="Overshoot in percent (rootlocus).",
                                                    show_default=False)] = None,
    settling_time: Annotated[float | None, typer.Option(help="Settling time in s (rootlocus).",
                                                        show_default=False)] = None,
    band: Annotated[float | None, typer.Option(help="Settling band in percent (rootlocus).",
                                               show_default=False)] = None,
    phase_margin: Annotated[float | None, typer.Option(help="Target phase margin in deg (zn-frequency).",
                                                       show_default=False)] = None,
    gain_margin: Annotated[float | None, typer.Option(help="Target gain margin in dB (zn-frequency).",
                                                      show_default=False)] = None,
    tau_c: Annotated[float | None, typer.Option(help="Closed-loop time constant in s (simc).",
                                                show_default=False)] = None,
    lambda_: Annotated[float | None, typer.Option("--lambda", help="IMC filter time constant in s (imc).",
                                                  show_default=False)] = None,
    identification: Annotated[str, typer.Option(help="FOPDT identification of a plant that is not FOPDT: "
                                                     "tangent, tangent-63, two-point or least-squares.")] = "tangent",
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """Tune one loop with a classical rule (Ziegler–Nichols, CHR, Cohen–Coon, SIMC, IMC, ...)."""
    from pidsynth.errors import NotApplicableError
    from pidsynth.synthesis.rules import tune as tune_rule

    if lambda_ is not None and rule != "imc":
        raise NotApplicableError(f"--lambda is the IMC filter time constant (rule imc); rule {rule!r} does not use "
                                 "it (for simc use --tau-c)")
    options = {
        "zeta": zeta, "overshoot": overshoot, "settling_time": settling_time, "band": band,
        "phase_margin": phase_margin, "gain_margin": gain_margin,
        "tau_c": lambda_ if lambda_ is not None else tau_c,
    }
    given = {key: value for key, value in options.items() if value is not None}
    result = tune_rule(_parse_plant(plant), rule, structure=structure, variant=variant,
                       filter_ratio=filter_ratio, identification=identification, **given)
    gains = result.gains
    data = {
        "kp": gains.kp,
        "ki": gains.ki if gains.ki else None,
        "kd": gains.kd if gains.kd else None,
        "ti": gains.ti, "td": gains.td,
        "tf": gains.tf if gains.kd else None,
        "b": gains.b, "c": gains.c,
        "rule": result.rule, "name": result.name, "variant": result.variant, "source": result.source,
        "structure": str(result.structure), "model": dict(result.model), "warnings": list(result.warnings),
    }
    if as_json:
        _echo_json(data)
        return
    from rich.table import Table

    console = _console()
    console.print(f"{result.name} ({result.rule}, variant {result.variant}), {result.structure}")
    table = Table("kp", "ki", "kd", "ti [s]", "td [s]", "tf [s]")
    table.add_row(*(_number(data[k]) for k in ("kp", "ki", "kd", "ti", "td", "tf")))
    console.print(table)
    model = ", ".join(f"{k} = {_number(v) if isinstance(v, float) else v}" for k, v in result.model.items())
    console.print(f"model: {model}")
    console.print(f"source: {result.source}")
    for warning in result.warnings:
        console.print(f"warning: {warning}", style="yellow")


# ------------------------------------------------------------------------------ analyze
@app.command()
@handle_errors
def analyze(
    plant: Annotated[str, typer.Argument(help="A plant expression or an FOPDT triple 'fopdt:K=2,T=1,L=0.2'.",
                                         show_default=False, metavar="PLANT")],
    controller: Annotated[str | None, typer.Option(help="The controller, e.g. 'pid:kp=3,ti=0.4,td=0.1' or "
                                                        "'pi:kp=1,ki=2' (default: C = 1).",
                                                   show_default=False)] = None,
    sample_time: Annotated[str | None, typer.Option(help="Analyse the sampled-data loop at this sample time "
                                                         "(s, or e.g. '10 ms').", show_default=False)] = None,
    method: Annotated[str, typer.Option(help="Controller discretization with --sample-time: tustin, backward, "
                                             "forward, zoh or matched.")] = "tustin",
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
) -> None:
    """Margins, sensitivity peaks, closed-loop poles and step metrics of L = C·P.

    Without --sample-time a plant with dead time is simulated as the exact ZOH
    plant at a fine step with the controller discretized there by Tustin (see
    the JSON 'simulation' entry). Overshoot and undershoot are in percent,
    phase margin in degrees.
    """
    from pidsynth.errors import NotApplicableError
    from pidsynth.loop_analysis import analyze_loop

    if method not in ("tustin", "backward", "forward", "zoh", "matched"):
        raise NotApplicableError(f"--method: expected tustin, backward, forward, zoh or matched, found {method!r}")
    try:
        gains = parse_controller(controller) if controller is not None else None
    except ExpressionError as exc:
        raise ExpressionError(f"--controller: {exc.message}", expression=exc.expression,
                              position=exc.position) from None
    dt = _parse_time(sample_time, "--sample-time")
    result = analyze_loop(_parse_plant(plant), gains, sample_time=dt, method=method)
    data = result.as_dict()
    if as_json:
        _echo_json(data)
        return
    from rich.table import Table

    console = _console()
    m = result.margins
    where = f" sampled at {format_time(dt)} ({method})" if dt else ""
    table = Table("margins of L = C·P" + where, "value", "at [rad/s]")
    table.add_row("gain margin", f"{_number(m.gm)} ({_number(m.gm_db)} dB)", _number(m.wcg))
    table.add_row("phase margin", f"{_number(m.pm)} deg", _number(m.wcp))
    table.add_row("delay margin", f"{_number(m.delay_margin)} s", "")
    table.add_row("Ms = max |S|", _number(m.ms), _number(m.w_ms))
    table.add_row("Mt = max |T|", _number(m.mt), _number(m.w_mt))
    console.print(table)
    steps = Table("unit step", "closed loop", "open loop (plant)")
    closed, opened = result.closed_loop_step, result.open_loop_step
    for label, key in (("rise time [s]", "rise_time"), ("settling time [s]", "settling_time"),
                       ("overshoot [%]", "overshoot"), ("peak", "peak"), ("peak time [s]", "peak_time"),
                       ("steady state", "steady_state")):
        steps.add_row(label, _number(getattr(closed, key)) if closed else "-",
                      _number(getattr(opened, key)) if opened else "-")
    console.print(steps)
    for label, reason in (("closed loop", result.closed_loop_step_reason),
                          ("open loop", result.open_loop_step_reason)):
        if reason:
            console.print(f"{label}: {reason}")
    plane = {"s": "s-plane", "z": "z-plane", "s-from-fine-sampling": "s-plane, dominant roots"}[result.pole_plane]
    poles = ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" if abs(p.imag) > 0 else f"{p.real:.4g}"
                      for p in sorted(result.closed_loop_poles, key=lambda p: -p.real)[:8])
    more = " ..." if result.closed_loop_poles.size > 8 else ""
    console.print(f"closed loop {'stable' if result.stable else 'UNSTABLE'}; poles ({plane}): {poles}{more}",
                  style=None if result.stable else "red")


# ------------------------------------------------------------------------------ entry point
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report it
EXIT_TERMINATED = 143  # 128 + SIGTERM


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every ``finally`` (temporary files) runs."""


def _raise_terminated(signum: int, frame: object) -> None:
    raise _Terminated()


def _interrupted(exc: BaseException) -> int:
    terminated = isinstance(exc, _Terminated) or isinstance(exc.__cause__, _Terminated)
    what = "terminated (SIGTERM)" if terminated else "interrupted"
    typer.echo(f"pidsynth: {what}; files written by earlier runs are unchanged", err=True)
    return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED


def main(argv: list[str] | None = None) -> int:
    """Run the command line (the ``pidsynth`` console script) and return the exit code.

    SIGINT (Ctrl-C) and SIGTERM end a command with one line on stderr and exit
    code 130 or 143; outputs are only ever replaced whole (see :mod:`pidsynth.cli_run`).
    """
    import signal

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
        exc.show()  # type: ignore[attr-defined]
        return EXIT_BAD_INPUT
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return code if isinstance(code, int) else EXIT_OK


# ``run`` and ``demo`` live in their own module; importing it registers them on ``app``.
from pidsynth import cli_run as _cli_run  # noqa: E402,F401
from pidsynth import cli_export as _cli_export  # noqa: E402,F401
from pidsynth import cli_init as _cli_init  # noqa: E402,F401
from pidsynth import cli_report as _cli_report  # noqa: E402,F401
from pidsynth import cli_batch as _cli_batch  # noqa: E402,F401
from pidsynth import cli_sweep as _cli_sweep  # noqa: E402,F401

if __name__ == "__main__":  # pragma: no cover
    # ``python -m pidsynth.cli``: the commands are registered on the imported module's app, not on __main__'s
    from pidsynth.cli import main as _main

    sys.exit(_main())
