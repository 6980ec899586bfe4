"""Commands that inspect without optimizing: ``validate``, ``plant`` and ``tune`` (``analyze`` has its own module)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from pidsynth.cli.common import echo_json, format_time, format_value, handle_errors, plain_console
from pidsynth.errors import NotApplicableError
from pidsynth.plant.expression import parse_plant
from pidsynth.results import plant_record
from pidsynth.spec import build_plant, load_spec, resolve
from pidsynth.synthesis.classical.rules import deprecation_note
from pidsynth.synthesis.classical.rules import tune as tune_rule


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
        **plant_record(plant),
        "A": plant.A.tolist(),
        "B": plant.B.tolist(),
        "C": plant.C.tolist(),
        "D": plant.D.tolist(),
        "sample_time": loaded.sample_time,
    }
    if as_json:
        echo_json(data)
        return

    console = plain_console()
    console.print(
        f"{plant.name}: {plant.ninputs} inputs, {plant.noutputs} outputs, "
        f"{plant.nstates} states; delays {plant.delay_model}; "
        + (f"sample time {format_time(loaded.sample_time)}" if loaded.sample_time else "continuous design")
    )
    if plant.input_map is None:
        table = Table("signal", "name", "unit", "dead time")
        for name, unit, delay in zip(plant.input_names, plant.input_units, plant.input_delay):
            table.add_row("input", name, unit or "-", format_time(delay))
        for name, unit, delay in zip(plant.output_names, plant.output_units, plant.output_delay):
            table.add_row("output", name, unit or "-", format_time(delay))
    else:
        # a dead time of its own in every element: show them as a matrix
        table = Table("dead time", *(f"{n} [{u}]" if u else n for n, u in zip(plant.input_names, plant.input_units)))
        for name, unit, row in zip(plant.output_names, plant.output_units, plant.element_delays()):
            table.add_row(
                f"{name} [{unit}]" if unit else name, *("0 (none)" if v != v else format_time(v) for v in row)
            )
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
            parse_plant(plant),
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
        echo_json(data)
        return

    console = plain_console()
    console.print(f"{result.name} ({result.rule}, variant {result.variant}), {result.structure}")
    table = Table("kp", "ki", "kd", "ti [s]", "td [s]", "tf [s]")
    table.add_row(*(format_value(value) for value in numbers.values()))
    console.print(table)
    model = ", ".join(f"{k} = {format_value(v) if isinstance(v, float) else v}" for k, v in result.model.items())
    console.print(f"model: {model}")
    console.print(f"source: {result.source}")
    for warning in result.warnings:
        console.print(f"warning: {warning}", style="yellow")
