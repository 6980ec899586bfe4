"""``pidsynth analyze``: the loop analysis of a plant, or the analysis a spec calls for.

The argument is a plant expression, an FOPDT triple or a spec file (an existing file, or a name ending in
``.yaml``/``.yml``):

* a plant expression, or a spec with a single-loop plant: margins, sensitivity peaks, closed-loop poles and
  step metrics of ``L = C·P`` (:func:`pidsynth.analysis.loops.analyze_loop`); a spec gives the plant, its
  sample time and discretization method, and its stored gains as the controller;
* a spec with a MIMO plant: the interaction measures of :mod:`pidsynth.analysis.interaction` (RGA at steady
  state and at the loops' crossover frequencies, RGA number, Niederlinski index, condition number, every
  pairing ranked with the reasons that rule pairings out) and where the spec's pairing ranks. The
  crossover frequencies are those the verifier measures for the spec's stored design (its loops' ``gains``
  or ``check.result``), plus any ``--frequency``;
* the classical toolbox (``--routh``, ``--jury``, ``--root-locus``, ``--w-plane``): the argument is then
  also a characteristic polynomial or an open loop in s or z, possibly with a symbolic gain ``K``
  (:mod:`pidsynth.analysis.polyexpr`), or a coefficient list; see :func:`analyze`.

Registered on :data:`pidsynth.cli.common.app` by :mod:`pidsynth.cli`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from pidsynth.analysis.interaction import InteractionAnalysis, PairingAssessment, interaction_analysis
from pidsynth.analysis.locusreport import PLOT_FORMATS, plot_locus
from pidsynth.analysis.loops import LoopAnalysis, analyze_loop
from pidsynth.analysis.polyexpr import ParsedExpression, parse_expression
from pidsynth.analysis.toolbox import (
    TextLine,
    ToolboxSection,
    ToolboxTarget,
    factors_section,
    jury_section,
    locus_equation,
    locus_section,
    routh_section,
    w_plane_section,
)
from pidsynth.analysis.zeros import transmission_zeros
from pidsynth.cli.common import echo_json, format_time, format_value, handle_errors, plain_console
from pidsynth.controller.gains import PIDGains
from pidsynth.controller.parse import parse_controller
from pidsynth.errors import ExpressionError, NotApplicableError
from pidsynth.pipeline import problem_from_spec
from pidsynth.plant.expression import parse_plant
from pidsynth.plant.lti import Plant
from pidsynth.reports.interaction import complete_pairing, loop_crossovers, pairing_rank
from pidsynth.spec import ResolvedSpec, load_spec, resolve
from pidsynth.testing import has_stored_design, stored_design
from pidsynth.units import parse_quantity
from pidsynth.verification.simulate import evaluate_design

__all__ = ["AnalysisFrequency", "analyze"]

METHODS = ("tustin", "backward", "forward", "zoh", "matched")
#: pairings the text output lists (best first, the spec's own added below them); --json lists every one
LISTED_PAIRINGS = 10


@dataclass(frozen=True)
class AnalysisFrequency:
    """A frequency at which the RGA is computed, and where it comes from."""

    #: rad/s
    omega: float
    #: e.g. ``"crossover of loop x"`` or ``"--frequency 0.1 Hz"``
    source: str


# ------------------------------------------------------------------------------ options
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


def _parse_frequency(value: str) -> float:
    try:
        omega = parse_quantity(value.strip(), "frequency")
    except ValueError as exc:
        raise NotApplicableError(f"--frequency: {exc}") from None
    if not (omega > 0 and math.isfinite(omega)):
        raise NotApplicableError(
            f"--frequency: expected a positive frequency in rad/s or with a unit such as '0.1 Hz', found {value!r}"
        )
    return omega


def _parse_gains(controller: str | None) -> PIDGains | None:
    try:
        return parse_controller(controller) if controller is not None else None
    except ExpressionError as exc:
        raise ExpressionError(
            f"--controller: {exc.message}", expression=exc.expression, position=exc.position
        ) from None


def _is_spec(text: str) -> bool:
    if text.lower().endswith((".yaml", ".yml")):
        return True
    try:
        return Path(text).is_file()
    except (OSError, ValueError):  # a long expression is no file name (too long, or a NUL)
        return False


# ------------------------------------------------------------------------------ the command
@handle_errors
def analyze(
    target: Annotated[
        str,
        typer.Argument(
            help="A plant expression, an FOPDT triple 'fopdt:K=2,T=1,L=0.2', or a spec file (.yaml); with the "
            "classical tests also a polynomial or open loop in s or z with a gain K, or '[a_n, ..., a_0]'.",
            show_default=False,
            metavar="PLANT|SPEC",
        ),
    ],
    controller: Annotated[
        str | None,
        typer.Option(
            help="The controller, e.g. 'pid:kp=3,ti=0.4,td=0.1' or 'pi:kp=1,ki=2' "
            "(default: a single-loop spec's stored gains, else C = 1).",
            show_default=False,
        ),
    ] = None,
    sample_time: Annotated[
        str | None,
        typer.Option(
            help="Analyse the sampled-data loop at this sample time (s, or e.g. '10 ms'; default: a spec's).",
            show_default=False,
        ),
    ] = None,
    method: Annotated[
        str | None,
        typer.Option(
            help="Controller discretization with a sample time: tustin, backward, forward, zoh or matched "
            "(default: a spec's, else tustin).",
            show_default=False,
        ),
    ] = None,
    frequency: Annotated[
        list[str] | None,
        typer.Option(
            "--frequency",
            help="MIMO spec: also compute the RGA at this frequency (rad/s, or e.g. '0.1 Hz'); with --w-plane: "
            "a frequency of the Bode data. Repeatable.",
            show_default=False,
        ),
    ] = None,
    routh: Annotated[
        bool,
        typer.Option(
            "--routh",
            help="Routh array of the continuous characteristic polynomial; with K in it, the stable range of K.",
        ),
    ] = False,
    jury: Annotated[
        bool,
        typer.Option(
            "--jury",
            help="Jury's test of the discrete characteristic polynomial (in z, or of the loop sampled at "
            "--sample-time); with K in it, the stable range of K.",
        ),
    ] = False,
    root_locus: Annotated[
        bool,
        typer.Option(
            "--root-locus",
            help="Root locus of 1 + K·L = 0 (z-plane with a z-expression or --sample-time): breakaway points, "
            "asymptotes, the gains at the stability boundary.",
        ),
    ] = False,
    w_plane_option: Annotated[
        bool,
        typer.Option(
            "--w-plane",
            help="The w-transform of the plant sampled (ZOH) at --sample-time, w = (2/T)(z-1)/(z+1), "
            "and its Bode data (at each --frequency, or a default table).",
        ),
    ] = False,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            help="With --root-locus: draw the locus to this file (.svg or .png).",
            show_default=False,
            metavar="FILE",
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
) -> None:
    """Loop analysis of L = C·P, the interaction analysis of a spec's MIMO plant, or the classical tests.

    For a plant expression or a single-loop spec: margins, sensitivity peaks,
    closed-loop poles and step metrics of L = C·P. Without a sample time a
    plant with dead time is simulated as the exact ZOH plant at a fine step
    with the controller discretized there by Tustin (see the JSON
    'simulation' entry). Overshoot and undershoot are in percent, phase
    margin in degrees.

    For a spec with a MIMO plant: the RGA at steady state and at the loops'
    crossover frequencies (those of the spec's stored gains or check.result,
    and each --frequency), the condition number, every pairing ranked with
    its RGA number and Niederlinski index and the reasons that rule it out,
    and where the spec's pairing ranks.

    The classical tests (--routh, --jury, --root-locus, --w-plane, any
    combination) also take a characteristic polynomial such as
    's^3 + 3*s^2 + 2*s + K' or 'z^3 + 0.8z^2 + 0.17z + 0.01', an open loop
    L with 1 + L = 0 such as 'K*(z+1)/(z-1)^2' or '1/(s*(s+1)*(s+2))'
    (times --controller), or coefficients '[1, 0.8, 0.17, 0.01]', highest
    power first. K is a symbolic gain: the Routh and Jury tests then give
    the exact range of K that keeps the loop stable. A plant in s with
    --sample-time is sampled by ZOH (dead time exact) for --jury,
    --root-locus and --w-plane. With a spec, --routh factors the plant's
    open-loop characteristic polynomial det(sI - A).
    """
    if method is not None and method not in METHODS:
        raise NotApplicableError(f"--method: expected {', '.join(METHODS[:-1])} or {METHODS[-1]}, found {method!r}")
    if plot is not None and not root_locus:
        raise NotApplicableError("--plot: draws the root locus; add --root-locus")
    if routh or jury or root_locus or w_plane_option:
        options = _ClassicalOptions(
            routh, jury, root_locus, w_plane_option, plot, [_parse_frequency(text) for text in frequency or ()]
        )
        _classical(
            target, _parse_gains(controller), _parse_time(sample_time, "--sample-time"), method, options, as_json
        )
        return
    frequencies = [AnalysisFrequency(_parse_frequency(text), f"--frequency {text}") for text in frequency or ()]
    gains = _parse_gains(controller)
    dt = _parse_time(sample_time, "--sample-time")
    if not _is_spec(target):
        if frequencies:
            raise NotApplicableError(
                "--frequency: the RGA needs a MIMO plant; give a spec file whose plant has several inputs and outputs"
            )
        result = analyze_loop(parse_plant(target), gains, sample_time=dt, method=method or "tustin")
        if as_json:
            echo_json(result.as_dict())
        else:
            _print_loop(plain_console(), result, dt, method or "tustin")
        return

    path = Path(target)
    resolved = resolve(load_spec(path))
    plant = resolved.manipulated_plant
    if not plant.is_siso:
        for option, value in (("--controller", controller), ("--sample-time", sample_time), ("--method", method)):
            if value is not None:
                raise NotApplicableError(
                    f"{option}: applies to a single loop; {path} has a {plant.noutputs} x {plant.ninputs} plant, "
                    "whose interaction analysis uses the spec's stored gains (add --frequency for other frequencies)"
                )
        _interaction(path, resolved, frequencies, as_json)
        return
    if frequencies:
        raise NotApplicableError(
            f"--frequency: {path} has a single-loop plant; the RGA needs a plant with several inputs and outputs"
        )
    _single_loop(path, resolved, gains, dt, method, as_json)


# ------------------------------------------------------------------------------ single loop
def _single_loop(
    path: Path, resolved: ResolvedSpec, gains: PIDGains | None, dt: float | None, method: str | None, as_json: bool
) -> None:
    spec = resolved.spec
    source = "--controller"
    if gains is None and has_stored_design(spec):
        stored, source = stored_design(spec)
        gains = stored[0]
    elif gains is None:
        source = "none (C = 1): the spec stores no gains; give --controller"
    dt = dt if dt is not None else resolved.sample_time
    method = method or spec.controller.method
    notes = []
    if dt is not None and spec.controller.prewarp is not None:
        notes.append("the spec's Tustin pre-warping is not applied here")
    result = analyze_loop(resolved.manipulated_plant, gains, sample_time=dt, method=method)
    if as_json:
        echo_json({"spec": str(path), "controller_source": source, "notes": notes, **result.as_dict()})
        return
    console = plain_console()
    lp = resolved.loops[0]
    plant = resolved.manipulated_plant
    console.print(
        f"{path}: single loop {plant.output_names[lp.output]} <- {plant.input_names[lp.input]}; controller: {source}"
    )
    _print_loop(console, result, dt, method)
    for note in notes:
        console.print(f"note: {note}")


def _print_loop(console: Console, result: LoopAnalysis, dt: float | None, method: str) -> None:
    m = result.margins
    where = f" sampled at {format_time(dt)} ({method})" if dt else ""
    table = Table("margins of L = C·P" + where, "value", "at [rad/s]")
    table.add_row("gain margin", f"{format_value(m.gm)} ({format_value(m.gm_db)} dB)", format_value(m.wcg))
    table.add_row("phase margin", f"{format_value(m.pm)} deg", format_value(m.wcp))
    table.add_row("delay margin", f"{format_value(m.delay_margin)} s", "")
    table.add_row("Ms = max |S|", format_value(m.ms), format_value(m.w_ms))
    table.add_row("Mt = max |T|", format_value(m.mt), format_value(m.w_mt))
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
            label,
            format_value(getattr(closed, key)) if closed else "-",
            format_value(getattr(opened, key)) if opened else "-",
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


# ------------------------------------------------------------------------------ MIMO: interaction
def _design_crossovers(resolved: ResolvedSpec) -> tuple[list[AnalysisFrequency], list[str], str | None]:
    """The verified crossovers of the spec's stored design, the loops without one, and the design's source."""
    spec = resolved.spec
    if not has_stored_design(spec):
        return [], [], None
    gains, source = stored_design(spec)
    problem = problem_from_spec(spec)
    with np.errstate(all="ignore"):  # a poor stored design may diverge; its crossovers are still defined
        evaluation = evaluate_design(problem, list(gains))
    found, missing = [], []
    for lp, omega in zip(problem.loops, loop_crossovers(evaluation)):
        if omega is None:
            missing.append(lp.name)
        else:
            found.append(AnalysisFrequency(omega, f"crossover of loop {lp.name}"))
    return found, missing, source


def _interaction(path: Path, resolved: ResolvedSpec, extra: list[AnalysisFrequency], as_json: bool) -> None:
    plant = resolved.manipulated_plant
    crossovers, missing, design = _design_crossovers(resolved)
    frequencies = crossovers + extra
    pairs = [(lp.output, lp.input) for lp in resolved.loops]
    try:
        analysis = interaction_analysis(
            plant, complete_pairing(pairs, plant.noutputs, plant.ninputs), [f.omega for f in frequencies]
        )
    except NotApplicableError as exc:
        raise NotApplicableError(f"{path}: {exc}") from exc
    scope = None
    if not frequencies:
        scope = (
            "steady state only: the spec stores no design (gains in every loop, or check.result) and no "
            "--frequency was given"
            if design is None
            else "steady state only: no loop of the stored design has a gain crossover; give --frequency"
        )
    loops = ", ".join(f"{plant.output_names[o]} <- {plant.input_names[i]}" for o, i in pairs)
    # with a dead time of its own in every element the delays do not factor out of det G: no zeros then
    zeros = transmission_zeros(plant).zeros if plant.input_map is None else None
    rank = pairing_rank(analysis)
    verdict = _verdict_line(analysis, rank, loops)
    if as_json:
        echo_json(
            {
                "spec": str(path),
                "plant": plant.name,
                "loops": [
                    {"name": lp.name, "output": plant.output_names[lp.output], "input": plant.input_names[lp.input]}
                    for lp in resolved.loops
                ],
                "design": design,
                "frequencies": [{"omega_rad_s": f.omega, "source": f.source} for f in frequencies],
                "loops_without_crossover": missing,
                "frequency_note": scope,
                "spec_pairing": {
                    "rank": rank,
                    "of": len(analysis.pairings),
                    "viable": None if analysis.chosen is None else analysis.chosen.viable,
                    "summary": verdict,
                },
                "interaction": analysis.to_dict(),
                "transmission_zeros": None
                if zeros is None
                else [{"re": float(z.real), "im": float(z.imag)} for z in zeros],
            }
        )
        return
    _print_interaction(path, resolved, analysis, frequencies, missing, design, scope, verdict)
    _print_zeros(zeros)


def _verdict_line(analysis: InteractionAnalysis, rank: int | None, loops: str) -> str:
    chosen = analysis.chosen
    if chosen is None or rank is None:
        return (
            f"the spec's loops ({loops}) do not pair every output with an input of its own: "
            "no pairing of the spec to rank"
        )
    ni = "" if chosen.niederlinski is None else f", Niederlinski index {format_value(chosen.niederlinski)}"
    numbers = f"RGA number {format_value(chosen.rga_number)}{ni}"
    state = "is viable" if chosen.viable else f"is ruled out: {'; '.join(chosen.reasons)}"
    return f"the spec's pairing {loops} ranks {rank} of {len(analysis.pairings)} and {state} ({numbers})"


def _print_interaction(
    path: Path,
    resolved: ResolvedSpec,
    analysis: InteractionAnalysis,
    frequencies: list[AnalysisFrequency],
    missing: list[str],
    design: str | None,
    scope: str | None,
    verdict: str,
) -> None:
    console = plain_console()
    plant = resolved.manipulated_plant
    console.print(f"{path}: {plant.name}, {plant.noutputs} x {plant.ninputs} plant; interaction analysis")
    if design is not None:
        console.print(f"design: {design} (crossovers as verified, each loop with the other loops closed)")
    if scope is not None:
        console.print(scope)
    for name in missing:
        console.print(f"loop {name} of the stored design has no gain crossover")
    outputs, inputs = analysis.output_names, analysis.input_names
    at = "0" if analysis.gain_frequency == 0 else f"j{format_value(analysis.gain_frequency)}"
    console.print(_matrix(f"steady-state RGA of G({at})", outputs, inputs, analysis.rga, format_value))
    for f, rga in zip(frequencies, analysis.at_crossover):
        title = f"RGA at {format_value(f.omega)} rad/s ({f.source}): magnitude and phase"
        console.print(_matrix(title, outputs, inputs, rga.rga, _polar))
    console.print(
        f"condition number of G({at}): {format_value(analysis.condition_number)} "
        "(depends on the signals' units; the RGA does not)"
    )
    _print_pairings(console, analysis, bool(frequencies))
    console.print(verdict, style=None if analysis.chosen is None or analysis.chosen.viable else "red")
    for warning in analysis.warnings:
        console.print(f"warning: {warning}", style="yellow")
    for note in analysis.notes:
        console.print(f"note: {note}")


def _print_zeros(zeros: np.ndarray | None) -> None:
    console = plain_console()
    if zeros is None:
        console.print("transmission zeros: not computed (the elements' own dead times do not factor out)")
        return
    listed = ", ".join(_complex(z) for z in zeros) or "none"
    console.print(f"transmission zeros (rad/s): {listed}")
    for z in zeros[zeros.real > 0]:
        console.print(
            f"warning: non-minimum-phase zero at s = {_complex(z)} rad/s: the coupled loops cannot "
            "be made much faster than it",
            style="yellow",
        )


def _complex(value: complex) -> str:
    z = complex(value)
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z.real)):
        return format_value(z.real)
    return f"{format_value(z.real)} {'+' if z.imag > 0 else '-'} {format_value(abs(z.imag))}j"


def _polar(value: complex) -> str:
    return f"{abs(value):.4g} ∠ {round(math.degrees(math.atan2(value.imag, value.real)), 1) + 0.0:g} deg"


def _matrix(
    title: str, outputs: tuple[str, ...], inputs: tuple[str, ...], values: np.ndarray, cell: Callable[[Any], str]
) -> Table:
    table = Table("", *inputs, title=title)
    for name, row in zip(outputs, values):
        table.add_row(name, *(cell(v if np.iscomplexobj(values) else float(v)) for v in row))
    return table


def _listed(analysis: InteractionAnalysis) -> list[tuple[int, PairingAssessment]]:
    """The pairings the text shows with their ranks: the best ones, and the spec's wherever it ranks."""
    shown: list[tuple[int, PairingAssessment]] = list(enumerate(analysis.pairings[:LISTED_PAIRINGS], start=1))
    rank = pairing_rank(analysis)
    if analysis.chosen is not None and rank is not None and rank > LISTED_PAIRINGS:
        shown.append((rank, analysis.chosen))
    return shown


def _print_pairings(console: Console, analysis: InteractionAnalysis, at_frequencies: bool) -> None:
    columns = ["rank", "pairing (output <- input)", "RGA number"]
    columns += ["at the frequencies"] if at_frequencies else []
    columns += ["NI", "verdict"]
    shown = _listed(analysis)
    count = len(analysis.pairings)
    more = count - len(shown)
    title = f"pairings, best first ({count})" + (f"; {more} more in --json" if more > 0 else "")
    table = Table(*columns, title=title)
    names = (analysis.output_names, analysis.input_names)
    chosen = analysis.chosen.pairing if analysis.chosen is not None else None
    for k, a in shown:
        row = [str(k), a.describe(*names) + (" (spec)" if a.pairing == chosen else ""), format_value(a.rga_number)]
        if at_frequencies:
            row.append(format_value(float(np.mean(a.rga_number_at_crossover))))
        row.append("n/a" if a.niederlinski is None else format_value(a.niederlinski))
        row.append("viable" if a.viable else "ruled out")
        table.add_row(*row)
    console.print(table)
    console.print(
        "RGA number: sum of |RGA - pairing| (0: no interaction)"
        + ("; at the frequencies: its mean over the frequencies above" if at_frequencies else "")
        + "; NI: Niederlinski index det G(0) / product of the paired gains"
    )
    for k, a in shown:
        if not a.viable:
            console.print(f"{k}. {a.describe(*names)} is ruled out: {'; '.join(a.reasons)}")


# ------------------------------------------------------------------------------ the classical toolbox
_TRIPLE = re.compile(r"\s*(fopdt|sopdt)\s*:", re.IGNORECASE)


@dataclass(frozen=True)
class _ClassicalOptions:
    routh: bool
    jury: bool
    root_locus: bool
    w_plane: bool
    plot: Path | None
    frequencies: list[float]


def _option(option: str, call: Callable[[], Any]) -> Any:
    """``call()`` with a bad-input error prefixed by the option it belongs to."""
    try:
        return call()
    except NotApplicableError as exc:
        raise NotApplicableError(f"{option}: {exc}") from None


def _classical(
    target: str, gains: PIDGains | None, dt: float | None, method: str | None, options: _ClassicalOptions, as_json: bool
) -> None:
    if options.frequencies and not options.w_plane:
        raise NotApplicableError("--frequency: with the classical tests it sets the --w-plane frequencies")
    if options.plot is not None:
        # before any computation: a wrong file name should not cost the analysis
        if options.plot.suffix.lower() not in PLOT_FORMATS:
            raise NotApplicableError(f"--plot: write the plot as .svg or .png, found {str(options.plot)!r}")
        if not options.plot.parent.is_dir():
            raise NotApplicableError(f"--plot: the directory of {str(options.plot)!r} does not exist")
    sections: list[ToolboxSection] = []
    data: dict[str, Any] = {"target": target}
    subject: ParsedExpression | Plant
    if _is_spec(target):
        path = Path(target)
        resolved = resolve(load_spec(path))
        plant = resolved.manipulated_plant
        data["spec"] = str(path)
        if options.routh:
            sections.append(factors_section(plant, str(path)))
        if not (options.jury or options.root_locus or options.w_plane):
            _emit(data, sections, as_json)
            return
        if not plant.is_siso:
            raise NotApplicableError(
                f"--jury, --root-locus and --w-plane apply to a single loop; {path} has a "
                f"{plant.noutputs} x {plant.ninputs} plant (--routh factors its open-loop poles)"
            )
        if gains is None and has_stored_design(resolved.spec):
            gains = stored_design(resolved.spec)[0][0]
        dt = dt if dt is not None else resolved.sample_time
        method = method or resolved.spec.controller.method
        subject = plant
        options = replace(options, routh=False)  # done above, on the plant itself
    elif _TRIPLE.match(target):
        subject = parse_plant(target)
    else:
        subject = parse_expression(target)
    loops = ToolboxTarget(subject, gains, dt, method or "tustin")
    if options.routh:
        sections.append(_option("--routh", lambda: routh_section(loops)))
    if options.jury:
        sections.append(_option("--jury", lambda: jury_section(loops)))
    if options.root_locus:
        section, report = _option("--root-locus", lambda: locus_section(loops))
        if options.plot is not None:
            written = plot_locus(report, options.plot, title=f"root locus of {locus_equation(report)}")
            section = replace(
                section,
                data={**section.data, "plot": str(written)},
                blocks=(*section.blocks, TextLine(f"plot: {written}")),
            )
        sections.append(section)
    if options.w_plane:
        sections.append(_option("--w-plane", lambda: w_plane_section(loops, options.frequencies)))
    _emit(data, sections, as_json)


def _emit(data: dict[str, Any], sections: list[ToolboxSection], as_json: bool) -> None:
    if as_json:
        echo_json({**data, **{section.key: section.data for section in sections}})
        return
    console = plain_console()
    for section in sections:
        for block in section.blocks:
            if isinstance(block, TextLine):
                console.print(block.text, style="red" if block.alarm else None)
                continue
            table = Table(*block.header, title=block.title or None)
            for row in block.rows:
                table.add_row(*row)
            console.print(table)
