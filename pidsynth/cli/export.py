"""``pidsynth export``: the verified recurrences of a result.json as C, Structured Text, Python or JSON.

Registered on :data:`pidsynth.cli.common.app` by :mod:`pidsynth.cli`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import typer

from pidsynth.cli.common import EXIT_OK, handle_errors
from pidsynth.errors import SpecError
from pidsynth.export import (
    AntiWindup,
    ExportLoop,
    ImplementationOptions,
    loops_from_result,
    render_targets,
    write_files,
)
from pidsynth.export.loops import loop_from_gains
from pidsynth.spec import load_spec, resolve, spec_error


def _read_result(path: Path) -> dict[str, Any]:
    text = path.read_text(encoding="utf-8")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise SpecError(f"{path}: expected the result.json of 'pidsynth run', but it is not JSON ({exc})") from exc


def _loops_from_gains_spec(path: Path, options: ImplementationOptions) -> tuple[ExportLoop, ...]:
    """Export loops from a spec's stored gains (``controller.loops[i].gains``) at its sample time and method."""
    spec = load_spec(path)
    resolved = resolve(spec)
    if resolved.sample_time is None:
        raise spec_error(spec, "sample_time", "exporting a recurrence needs the spec's sample_time")
    loops: list[ExportLoop] = []
    for lp in resolved.loops:
        gains = lp.stored_gains
        if gains is None:
            raise spec_error(
                spec, lp.path, f"loop {lp.name!r} stores no gains (controller.loops[].gains: {{kp, ki, kd}})"
            )
        loops.append(
            loop_from_gains(
                lp.name,
                gains,
                resolved.sample_time,
                spec.controller.method,
                prewarp=spec.controller.prewarp,
                options=options,
            )
        )
    return tuple(loops)


@handle_errors
def export_command(
    result: Annotated[
        Path,
        typer.Argument(
            help="The result.json of a run, or a spec whose loops store gains.", show_default=False, metavar="RESULT"
        ),
    ],
    target: Annotated[
        list[str], typer.Option("--target", "-t", help="c, st, python or json (repeatable).", show_default=False)
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Directory for the generated files.", show_default=False)],
    fixed_point: Annotated[
        str | None,
        typer.Option("--fixed-point", metavar="Qm.n", help="C: also a fixed-point version (Q15, Q31, Q7.24, ...)."),
    ] = None,
    double: Annotated[bool, typer.Option("--double/--float", help="C floating-point precision.")] = True,
    u_min: Annotated[float, typer.Option(help="Lower output limit (plant input unit).")] = -math.inf,
    u_max: Annotated[float, typer.Option(help="Upper output limit (plant input unit).")] = math.inf,
    rate_limit: Annotated[float, typer.Option(help="Largest output change per second.")] = math.inf,
    anti_windup: Annotated[str, typer.Option(help="none, clamping or back_calculation.")] = "clamping",
    tracking_time: Annotated[
        float | None, typer.Option(help="Back-calculation tracking time in s (default: the sample time).")
    ] = None,
) -> int:
    """Export the discrete controllers of RESULT for a target (files go to --out)."""
    try:
        mode = AntiWindup(anti_windup)
    except ValueError as exc:
        raise SpecError(f"--anti-windup must be none, clamping or back_calculation, found {anti_windup!r}") from exc
    options = ImplementationOptions(u_min, u_max, rate_limit, mode, tracking_time)
    if result.suffix.lower() in (".yaml", ".yml"):
        loops = _loops_from_gains_spec(result, options)
    else:
        loops = loops_from_result(_read_result(result), options)
    rendered = render_targets(loops, target, precision="double" if double else "float", fixed_point=fixed_point)
    for path in write_files(out, rendered.files):
        typer.echo(f"wrote {path}")
    for report in rendered.fixed_point_reports:
        typer.echo(f"fixed point: {report.describe()}")
    return EXIT_OK
