"""Commands that inspect without optimizing: ``validate``, ``plant`` and ``tune`` (``analyze`` has its own module)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from pidsynth.analysis.interaction import relative_gain_array
from pidsynth.cli.common import echo_json, format_time, format_value, handle_errors, plain_console
from pidsynth.errors import NotApplicableError
from pidsynth.plant.expression import parse_plant
from pidsynth.plant.lti import Plant
from pidsynth.results import plant_record
from pidsynth.spec import build_plant, load_spec, resolve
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
#: a pole this close to the imaginary axis (relative to the fastest pole) is on it: an integrator or undamped mode
_AXIS_TOLERANCE = 1e-9
#: poles this close to each other (relative) are one repeated pole in the summary
_REPEATED_TOLERANCE = 1e-6


@dataclass(frozen=True)
class _Mode:
    """A real pole or a complex pair (``pole`` the one with Im > 0), ``count`` times."""

    pole: complex
    count: int

    @property
    def is_pair(self) -> bool:
        return self.pole.imag > 0


@dataclass(frozen=True)
class _Stability:
    """The open loop's stability from its poles: ``verdict`` and the sentence that explains it."""

    verdict: str  # "stable", "marginally stable" or "unstable"
    unstable_poles: int
    explanation: str


def _natural_frequency_hz(p: complex) -> float:
    return abs(p) / (2 * math.pi)


def _damping(p: complex) -> float:
    """ζ = −Re p / |p| (1 for a stable real pole, < 0 unstable); NaN for a pole at 0."""
    return -p.real / abs(p) + 0.0 if p != 0 else math.nan  # + 0.0: an undamped pole has ζ = 0, not -0


def _axis_tolerance(poles: np.ndarray) -> float:
    return _AXIS_TOLERANCE * max(1.0, float(np.max(np.abs(poles)))) if poles.size else _AXIS_TOLERANCE


def _cleaned_poles(plant: Plant) -> np.ndarray:
    """The poles with round-off set to zero (on the axis, on the real line), slowest first."""
    poles = np.asarray(plant.poles(), dtype=complex)
    tol = _axis_tolerance(poles)
    re = np.where(np.abs(poles.real) <= tol, 0.0, poles.real)
    im = np.where(np.abs(poles.imag) <= tol, 0.0, poles.imag)
    cleaned = re + 1j * im
    order = np.lexsort((cleaned.imag, cleaned.real, np.abs(cleaned)))
    return np.asarray(cleaned[order])


def _modes(poles: np.ndarray) -> list[_Mode]:
    """Real poles and complex pairs (one entry per pair), repeated ones counted once."""
    modes: list[_Mode] = []
    for p in (complex(v) for v in poles if v.imag >= 0):
        size = 2 if p.imag > 0 else 1
        for k, m in enumerate(modes):
            if abs(m.pole - p) <= _REPEATED_TOLERANCE * max(1.0, abs(p)):
                modes[k] = _Mode(m.pole, m.count + size)
                break
        else:
            modes.append(_Mode(p, size))
    return modes


def _stability(plant: Plant, poles: np.ndarray) -> _Stability:
    """Stable (every pole in the open left half-plane), marginally stable or unstable."""
    n = poles.size
    if n == 0:
        return _Stability("stable", 0, "stable (a static gain: no poles)")
    right = int(np.sum(poles.real > 0))
    axis = poles[poles.real == 0]
    integrators = int(np.sum(axis == 0))
    if right:
        return _Stability(
            "unstable",
            right,
            f"unstable ({_count(right, 'pole')} of {n} in the right half-plane: the response diverges)",
        )
    if not axis.size:
        where = "the pole in" if n == 1 else f"all {n} poles in"
        return _Stability("stable", 0, f"stable ({where} the left half-plane)")
    # a repeated pole on the axis is bounded only if it has a full set of eigenvectors (e.g. two
    # separate integrators); a Jordan chain (a double integrator) grows like t
    defective = False
    for value in {complex(v) for v in axis}:
        algebraic = int(np.sum(axis == value))
        shifted = plant.A - value * np.eye(plant.nstates)
        # the pole is known to round-off only: a loose rank tolerance keeps its eigenvector
        rank = int(np.linalg.matrix_rank(shifted, tol=1e-8 * max(1.0, float(np.linalg.norm(shifted, 2)))))
        geometric = plant.nstates - rank
        defective = defective or geometric < algebraic
    what = [f"{integrators} integrator{'s' if integrators != 1 else ''}"] if integrators else []
    if axis.size > integrators:
        what.append(f"{axis.size - integrators} undamped oscillatory pole{'s' if axis.size - integrators != 1 else ''}")
    where = f"{axis.size} pole{'s' if axis.size != 1 else ''} on the imaginary axis: {', '.join(what)}"
    if defective:
        return _Stability("unstable", 0, f"unstable ({where}, repeated in a chain: the response grows without bound)")
    others = "; the others in the left half-plane" if axis.size < n else ""
    return _Stability("marginally stable", 0, f"marginally stable ({where}{others})")


def _gain_unit(output_unit: str, input_unit: str) -> str:
    """``um/A``, ``mol%/(lb/min)``, ``1/A``, or an empty string for two unitless signals."""
    if not input_unit:
        return output_unit
    denominator = f"({input_unit})" if any(c in input_unit for c in "/* ") else input_unit
    return f"{output_unit or '1'}/{denominator}"


def _manipulated_inputs(plant: Plant, disturbances: int) -> list[int]:
    """The inputs the loops may drive: a spec's disturbance inputs come after them (see ``resolve``)."""
    return list(range(plant.ninputs - disturbances))


def _steady_state_rga(plant: Plant, inputs: list[int]) -> tuple[np.ndarray | None, str]:
    """The RGA of the steady-state gain from ``inputs``, or None and why it is not given."""
    if plant.noutputs < 2 and len(inputs) < 2:
        return None, "a single loop (the RGA of one pairing is 1)"
    if plant.noutputs != len(inputs):
        return None, (
            f"not square ({plant.noutputs} outputs, {len(inputs)} manipulated inputs); "
            "choose as many inputs as outputs to pair"
        )
    gain = plant.dc_gain()[:, inputs]
    try:
        rga = relative_gain_array(gain)
    except NotApplicableError as exc:
        return None, str(exc)
    if not np.all(np.isfinite(rga)):
        return None, "the steady-state gain matrix is singular"
    return rga, ""


@dataclass(frozen=True)
class _PlantSummary:
    """What ``pidsynth plant`` tells before the matrices."""

    poles: np.ndarray  # slowest first, round-off cleaned
    stability: _Stability
    dc_gain: np.ndarray  # outputs x every input (disturbances too)
    dc_gain_units: list[list[str]]
    rga: np.ndarray | None
    rga_inputs: list[int]
    rga_reason: str  # why there is no RGA

    def as_json(self, plant: Plant) -> dict[str, Any]:
        """The keys ``pidsynth plant --json`` adds to the plant record."""
        return {
            "poles": [
                {
                    "re": float(p.real),
                    "im": float(p.imag),
                    "frequency_hz": _natural_frequency_hz(complex(p)),
                    "damping": _damping(complex(p)),
                }
                for p in self.poles
            ],
            "stable": self.stability.verdict == "stable",
            "stability": self.stability.verdict,
            "unstable_poles": self.stability.unstable_poles,
            "dc_gain": [[float(v) for v in row] for row in self.dc_gain],
            "dc_gain_units": self.dc_gain_units,
            "rga": self.rga.tolist() if self.rga is not None else None,
            "rga_inputs": [plant.input_names[j] for j in self.rga_inputs] if self.rga is not None else None,
        }


def _plant_summary(plant: Plant, disturbances: int) -> _PlantSummary:
    """Poles, stability, DC gains and the steady-state RGA of the manipulated inputs."""
    poles = _cleaned_poles(plant)
    inputs = _manipulated_inputs(plant, disturbances)
    rga, rga_reason = _steady_state_rga(plant, inputs)
    units = [[_gain_unit(out_unit, in_unit) for in_unit in plant.input_units] for out_unit in plant.output_units]
    return _PlantSummary(poles, _stability(plant, poles), plant.dc_gain(), units, rga, inputs, rga_reason)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'s' if n != 1 else ''}"


def _signal(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def _pole_text(p: complex) -> str:
    if p.imag > 0:
        return f"{p.real:.6g} ± {p.imag:.6g}j"
    return f"{p.real:.6g}"


def _pole_note(m: _Mode) -> str:
    p = m.pole
    if p == 0:
        return "integrator"
    if p.real > 0:
        return "unstable" if p.imag == 0 else "unstable oscillation"
    if p.real == 0:
        return "undamped"
    if m.is_pair:
        # below ζ = 0.1 the resonance peak exceeds 14 dB: the modes a controller has to respect
        return "resonance" if _damping(p) < 0.1 else "oscillatory"
    return f"τ = {format_time(-1.0 / p.real)}"


def _print_summary(console: Console, plant: Plant, summary: _PlantSummary, disturbances: int) -> None:
    """The part a person reads first: stability, poles, DC gains, RGA."""
    console.print(f"open loop: {summary.stability.explanation}")
    if summary.poles.size:
        table = Table(
            "pole [rad/s]",
            "count",
            "frequency [Hz]",
            "damping ζ",
            "note",
            title="poles (frequency |p|/2π, damping −Re p/|p|)",
            title_justify="left",
        )
        for m in _modes(summary.poles):
            table.add_row(
                _pole_text(m.pole),
                str(m.count),
                format_value(_natural_frequency_hz(m.pole)),
                format_value(_damping(m.pole)) if m.pole != 0 else "-",
                _pole_note(m),
            )
        console.print(table)
    gains = Table(
        "",
        *(_signal(n, u) for n, u in zip(plant.input_names, plant.input_units)),
        title="DC gain",
        title_justify="left",
    )
    for i, (name, unit) in enumerate(zip(plant.output_names, plant.output_units)):
        cells = []
        for j, value in enumerate(summary.dc_gain[i]):
            gain_unit = summary.dc_gain_units[i][j]
            text = format_value(float(value) + 0.0) + (" (integrates)" if math.isinf(value) else "")
            cells.append(f"{text} {gain_unit}".rstrip() if math.isfinite(value) else text)
        gains.add_row(_signal(name, unit), *cells)
    console.print(gains)
    if plant.noutputs < 2:
        return
    rga = summary.rga
    if rga is None:
        console.print(f"RGA at steady state: not given, {summary.rga_reason}")
        return
    left_out = plant.input_names[plant.ninputs - disturbances :] if disturbances else ()
    title = "RGA at steady state" + (
        f" (manipulated inputs; the disturbance{'s' if len(left_out) != 1 else ''} {', '.join(left_out)} left out)"
        if left_out
        else ""
    )
    table = Table("", *(plant.input_names[j] for j in summary.rga_inputs), title=title, title_justify="left")
    for name, row in zip(plant.output_names, rga):
        table.add_row(name, *(f"{v + 0.0:.4g}" for v in row))  # + 0.0: no "-0"
    console.print(table)


@handle_errors
def plant_command(
    spec: Annotated[Path, typer.Argument(help="The YAML spec file.", show_default=False, metavar="SPEC")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
) -> None:
    """Show the plant of a spec: poles, stability, DC gains, RGA, then signals, delays and matrices.

    The poles are listed with their natural frequencies in Hz (the pole's
    magnitude over 2π) and damping ratios, complex pairs as one row; the DC gains in output unit per
    input unit; the relative gain array at steady state for a square MIMO
    plant (the manipulated inputs only: a spec's disturbances are left out).
    """
    loaded = load_spec(spec)
    plant = build_plant(loaded)
    disturbances = len(loaded.plant.disturbances)
    summary = _plant_summary(plant, disturbances)
    data = {
        **plant_record(plant),
        "A": plant.A.tolist(),
        "B": plant.B.tolist(),
        "C": plant.C.tolist(),
        "D": plant.D.tolist(),
        "sample_time": loaded.sample_time,
        **summary.as_json(plant),
    }
    if as_json:
        echo_json(data)
        return

    console = plain_console()
    console.print(
        f"{plant.name}: {_count(plant.ninputs, 'input')}, {_count(plant.noutputs, 'output')}, "
        f"{_count(plant.nstates, 'state')}; delays {plant.delay_model}; "
        + (f"sample time {format_time(loaded.sample_time)}" if loaded.sample_time else "continuous design")
    )
    _print_summary(console, plant, summary, disturbances)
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
