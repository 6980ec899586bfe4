"""Commands that inspect without optimizing: ``validate``, ``plant``, ``tune`` and ``analyze``."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from pidsynth.analysis.loops import analyze_loop, json_value
from pidsynth.cli.common import format_time, handle_errors
from pidsynth.controller.parse import parse_controller
from pidsynth.errors import ExpressionError, NotApplicableError
from pidsynth.plant.expression import parse_plant
from pidsynth.plant.lti import Plant
from pidsynth.spec import build_plant, load_spec, resolve
from pidsynth.synthesis.classical.rules import deprecation_note
from pidsynth.synthesis.classical.rules import tune as tune_rule
from pidsynth.units import parse_quantity


def _echo_json(data: Any) -> None:
    typer.echo(json.dumps(json_value(data), indent=2, allow_nan=False))


def _console() -> Console:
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
    if value is None:
        return None
    try:
        seconds = parse_quantity(value.strip(), "time")
    except ValueError as exc:
        raise NotApplicableError(f"{option}: {exc}") from None
    if not seconds > 0:
        raise NotApplicableError(f"{option}: expected a positive time, found {value!r}")
    return seconds


def _parse_plant(text: str) -> Plant:
    return parse_plant(text)


# ------------------------------------------------------------------------------ validate
@handle_errors
def validate(
    spec: Annotated[Path, typer.Argument(help="The YAML spec file.", show_default=False, metavar="SPEC")],
) -> None:
    """Check a spec (schema, plant, names); print a summary or the first error."""
    resolved = resolve(load_spec(spec))
    plant = resolved.plant
    parts = [
        f"{plant.ninputs} input{'s' if plant.ninputs != 1 else ''}",
        f"{plant.noutputs} output{'s' if plant.noutputs != 1 else ''}",
        f"{plant.nstates} state{'s' if plant.nstates != 1 else ''}",
    ]
    if plant.has_delay:
        parts.append("dead time")
    counts = [
        f"{len(resolved.loops)} loop{'s' if len(resolved.loops) != 1 else ''}",
        f"{len(resolved.scenarios)} scenario{'s' if len(resolved.scenarios) != 1 else ''}",
        f"{len(resolved.requirements)} requirement{'s' if len(resolved.requirements) != 1 else ''}",
    ]
    timing = (
        f"sample time {format_time(resolved.sample_time)}"
        if resolved.sample_time is not None
        else "continuous-time design"
    )
    typer.echo(f"{spec}: ok (plant: {', '.join(parts)}; {', '.join(counts)}; {timing})")


# ------------------------------------------------------------------------------ plant
@handle_errors
def plant_command(
    spec: Annotated[Path, typer.Argument(help="The YAML spec file.", show_default=False, metavar="SPEC")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
) -> None:
    """Show the plant of a spec: state-space matrices, signals, units, delays."""
    loaded = load_spec(spec)
    plant = build_plant(loaded)
    data = {
        "name": plant.name,
        "A": plant.A.tolist(),
        "B": plant.B.tolist(),
        "C": plant.C.tolist(),
        "D": plant.D.tolist(),
        "states": plant.nstates,
        "inputs": list(plant.input_names),
        "outputs": list(plant.output_names),
        "input_units": list(plant.input_units),
        "output_units": list(plant.output_units),
        "input_delay": list(plant.input_delay),
        "output_delay": list(plant.output_delay),
        "delay_model": plant.delay_model,
        "sample_time": loaded.sample_time,
    }
    if as_json:
        _echo_json(data)
        return

    console = _console()
    console.print(
        f"{plant.name}: {plant.ninputs} inputs, {plant.noutputs} outputs, "
        f"{plant.nstates} states; delays {plant.delay_model}; "
        + (f"sample time {format_time(loaded.sample_time)}" if loaded.sample_time else "continuous design")
    )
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
@handle_errors
def tune(
    plant: Annotated[
        str,
        typer.Argument(
            help="A plant expression, e.g. '2*exp(-0.2*s)/(s+1)', or an FOPDT triple 'fopdt:K=2,T=1,L=0.2'.",
            show_default=False,
            metavar="PLANT",
        ),
    ],
    rule: Annotated[
        str,
        typer.Option("--rule", help="Rule id, e.g. zn-step, zn-ultimate, cohen-coon, simc, imc.", show_default=False),
    ],
    structure: Annotated[str, typer.Option(help="Controller structure: p, pi, pd or pid.")] = "pid",
    variant: Annotated[
        str | None, typer.Option(help="A published variant of the rule (default: the rule's own).", show_default=False)
    ] = None,
    filter_ratio: Annotated[float, typer.Option(help="Derivative filter ratio N (tf = td/N).")] = 10.0,
    zeta: Annotated[float | None, typer.Option(help="Damping ratio (rootlocus).", show_default=False)] = None,
    overshoot: Annotated[
        float | None, typer.Option(help="Overshoot in percent (rootlocus).", show_default=False)
    ] = None,
    settling_time: Annotated[
        float | None, typer.Option(help="Settling time in s (rootlocus).", show_default=False)
    ] = None,
    band: Annotated[
        float | None, typer.Option(help="Settling band in percent (rootlocus).", show_default=False)
    ] = None,
    phase_margin: Annotated[
        float | None, typer.Option(help="Target phase margin in deg (zn-frequency).", show_default=False)
    ] = None,
    gain_margin: Annotated[
        float | None, typer.Option(help="Target gain margin in dB (zn-frequency).", show_default=False)
    ] = None,
    tau_c: Annotated[
        float | None, typer.Option(help="Closed-loop time constant in s (simc).", show_default=False)
    ] = None,
    lambda_: Annotated[
        float | None, typer.Option("--lambda", help="IMC filter time constant in s (imc).", show_default=False)
    ] = None,
    identification: Annotated[
        str,
        typer.Option(
            help="FOPDT identification of a plant that is not FOPDT: tangent, tangent-63, two-point or least-squares."
        ),
    ] = "tangent",
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """Tune one loop with a classical rule (Ziegler–Nichols, CHR, Cohen–Coon, SIMC, IMC, ...)."""
    if lambda_ is not None and rule != "imc":
        raise NotApplicableError(
            f"--lambda is the IMC filter time constant (rule imc); rule {rule!r} does not use it (for simc use --tau-c)"
        )
    options = {
        "zeta": zeta,
        "overshoot": overshoot,
        "settling_time": settling_time,
        "band": band,
        "phase_margin": phase_margin,
        "gain_margin": gain_margin,
        "tau_c": lambda_ if lambda_ is not None else tau_c,
    }
    given = {key: value for key, value in options.items() if value is not None}
    note = deprecation_note(variant)
    if note is not None:
        typer.echo(f"pidsynth: note: {note}", err=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # said once, above
        result = tune_rule(
            _parse_plant(plant),
            rule,
            structure=structure,
            variant=variant,
            filter_ratio=filter_ratio,
            identification=identification,
            **given,
        )
    gains = result.gains
    numbers: dict[str, float | None] = {
        "kp": gains.kp,
        "ki": gains.ki if gains.ki else None,
        "kd": gains.kd if gains.kd else None,
        "ti": gains.ti,
        "td": gains.td,
        "tf": gains.tf if gains.kd else None,
    }
    data = {
        **numbers,
        "b": gains.b,
        "c": gains.c,
        "rule": result.rule,
        "name": result.name,
        "variant": result.variant,
        "source": result.source,
        "structure": str(result.structure),
        "model": dict(result.model),
        "warnings": list(result.warnings),
    }
    if as_json:
        _echo_json(data)
        return

    console = _console()
    console.print(f"{result.name} ({result.rule}, variant {result.variant}), {result.structure}")
    table = Table("kp", "ki", "kd", "ti [s]", "td [s]", "tf [s]")
    table.add_row(*(_number(value) for value in numbers.values()))
    console.print(table)
    model = ", ".join(f"{k} = {_number(v) if isinstance(v, float) else v}" for k, v in result.model.items())
    console.print(f"model: {model}")
    console.print(f"source: {result.source}")
    for warning in result.warnings:
        console.print(f"warning: {warning}", style="yellow")


# ------------------------------------------------------------------------------ analyze
@handle_errors
def analyze(
    plant: Annotated[
        str,
        typer.Argument(
            help="A plant expression or an FOPDT triple 'fopdt:K=2,T=1,L=0.2'.", show_default=False, metavar="PLANT"
        ),
    ],
    controller: Annotated[
        str | None,
        typer.Option(
            help="The controller, e.g. 'pid:kp=3,ti=0.4,td=0.1' or 'pi:kp=1,ki=2' (default: C = 1).", show_default=False
        ),
    ] = None,
    sample_time: Annotated[
        str | None,
        typer.Option(
            help="Analyse the sampled-data loop at this sample time (s, or e.g. '10 ms').", show_default=False
        ),
    ] = None,
    method: Annotated[
        str,
        typer.Option(help="Controller discretization with --sample-time: tustin, backward, forward, zoh or matched."),
    ] = "tustin",
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
) -> None:
    """Margins, sensitivity peaks, closed-loop poles and step metrics of L = C·P.

    Without --sample-time a plant with dead time is simulated as the exact ZOH
    plant at a fine step with the controller discretized there by Tustin (see
    the JSON 'simulation' entry). Overshoot and undershoot are in percent,
    phase margin in degrees.
    """
    if method not in ("tustin", "backward", "forward", "zoh", "matched"):
        raise NotApplicableError(f"--method: expected tustin, backward, forward, zoh or matched, found {method!r}")
    try:
        gains = parse_controller(controller) if controller is not None else None
    except ExpressionError as exc:
        raise ExpressionError(
            f"--controller: {exc.message}", expression=exc.expression, position=exc.position
        ) from None
    dt = _parse_time(sample_time, "--sample-time")
    result = analyze_loop(_parse_plant(plant), gains, sample_time=dt, method=method)
    data = result.as_dict()
    if as_json:
        _echo_json(data)
        return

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
    for label, key in (
        ("rise time [s]", "rise_time"),
        ("settling time [s]", "settling_time"),
        ("overshoot [%]", "overshoot"),
        ("peak", "peak"),
        ("peak time [s]", "peak_time"),
        ("steady state", "steady_state"),
    ):
        steps.add_row(
            label, _number(getattr(closed, key)) if closed else "-", _number(getattr(opened, key)) if opened else "-"
        )
    console.print(steps)
    for label, reason in (("closed loop", result.closed_loop_step_reason), ("open loop", result.open_loop_step_reason)):
        if reason:
            console.print(f"{label}: {reason}")
    plane = {"s": "s-plane", "z": "z-plane", "s-from-fine-sampling": "s-plane, dominant roots"}[result.pole_plane]
    poles = ", ".join(
        f"{p.real:.4g}{p.imag:+.4g}j" if abs(p.imag) > 0 else f"{p.real:.4g}"
        for p in sorted(result.closed_loop_poles, key=lambda p: -p.real)[:8]
    )
    more = " ..." if result.closed_loop_poles.size > 8 else ""
    console.print(
        f"closed loop {'stable' if result.stable else 'UNSTABLE'}; poles ({plane}): {poles}{more}",
        style=None if result.stable else "red",
    )
