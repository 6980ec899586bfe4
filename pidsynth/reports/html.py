"""The self-contained HTML report of a synthesis result.

:func:`render_report` re-evaluates every classical baseline with the
independent verifier (:func:`pidsynth.verification.simulate.evaluate_design`), so
the optimum and the rules are drawn from the same kind of numbers, builds the
figures (:mod:`pidsynth.reports.plots`) and fills the jinja2 template
``templates/report.html.j2``. The page holds everything inline (CSS, SVG) and
makes no request when it is opened.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from pidsynth.analysis.closedloop import output_sensitivity
from pidsynth.analysis.zeros import transmission_zeros
from pidsynth.constraints.base import Evaluation, Requirement, RequirementResult
from pidsynth.constraints.frequency_domain import (
    ComplementarySensitivityPeak,
    SensitivityPeak,
)
from pidsynth.constraints.time_domain import Overshoot, PeakControl, SettlingTime
from pidsynth.controller.gains import PIDGains
from pidsynth.export.c import render_c
from pidsynth.export.loops import loops_from_result
from pidsynth.export.python import render_python
from pidsynth.problem import Problem, ScenarioKind
from pidsynth.reports import nonlinear, plots
from pidsynth.reports.figures import Draw, FigureQueue, draw_now
from pidsynth.reports.formatting import format_number
from pidsynth.reports.gain_effects import gain_effects, gain_effects_context
from pidsynth.reports.headline import headline_context
from pidsynth.reports.interaction import interaction_context
from pidsynth.reports.locus import loop_locus
from pidsynth.reports.plots import Band, LoopCurves, SensitivityCurves, Series, Trace
from pidsynth.results import write_atomic
from pidsynth.synthesis.result import SynthesisResult
from pidsynth.verification.simulate import (
    closed_loop_poles,
    controller_responses,
    evaluate_design,
    loop_gains,
    plant_response,
    simulate_scenarios,
)
from pidsynth.version import __version__

if TYPE_CHECKING:
    import jinja2

SECTIONS = (
    ("verdict", "1. Verdict"),
    ("baselines", "2. Optimum vs classical baselines"),
    ("time", "3. Time responses"),
    ("frequency", "4. Frequency domain"),
    ("poles", "5. Poles"),
    ("gains", "6. How each gain moves the metrics"),
    ("plant", "7. Plant"),
    ("controllers", "8. Controllers as deployed"),
    ("solver", "9. Solver"),
)
_FREQUENCY_PLOT_POINTS = 800
_LOCUS_FACTORS = np.logspace(-1.5, 1.5, 61)
_LOCUS_MAX_POLES = 80


@dataclass(frozen=True)
class Design:
    """One set of gains as the report shows it: its trace style, gains, verdict rows and evaluation."""

    trace: Trace
    gains: tuple[PIDGains, ...]
    requirements: tuple[RequirementResult, ...]
    objective: float
    stable: bool
    evaluation: Evaluation | None
    note: str = ""


# ---------------------------------------------------------------------- formatting
def _display_margin(r: RequirementResult) -> float | None:
    """Margin to the limit in the display unit (positive: met with room)."""
    req = r.requirement
    measured, limit = req.to_display(r.measured), req.to_display(r.limit)
    if measured is None or limit is None or not math.isfinite(measured):
        return r.margin if math.isinf(r.margin) else None
    return limit - measured if req.upper else measured - limit


def requirement_key(r: RequirementResult) -> tuple[str, str | None, str | None]:
    return (r.name, r.loop, r.scenario)


def requirement_row(r: RequirementResult) -> dict[str, Any]:
    """The template's view of one verified requirement."""
    req = r.requirement
    unit = req.unit
    return {
        "name": r.name,
        "loop": r.loop or "all",
        "scenario": r.scenario or "–",
        "limit": req.describe_limit(),
        "measured": format_number(req.to_display(r.measured)),
        "claimed": format_number(req.to_display(r.claimed)) if r.claimed is not None else "–",
        "margin": format_number(_display_margin(r)),
        "unit": unit,
        "met": r.met,
        "hard": r.hard,
        "detail": r.detail,
        # by how much a failed requirement misses its limit, in its own unit ("" when met)
        "miss": "" if r.met else req.describe_miss(r.measured),
    }


# ---------------------------------------------------------------------- designs
def _designs(result: SynthesisResult) -> list[Design]:
    """The optimum (its verified evaluation) and every baseline, re-simulated by the verifier.

    A baseline needs only its time responses and poles here (its loop gains
    are computed on the plot grid), so the verifier's dense frequency sweep is
    skipped for it.
    """
    problem = result.problem
    opts = problem.verification
    out = [
        Design(
            Trace("optimum", plots.OPTIMUM_COLOUR, optimum=True),
            tuple(result.gains),
            result.verdict.requirements,
            result.verdict.objective,
            result.verdict.stable,
            result.evaluation or evaluate_design(problem, list(result.gains)),
        )
    ]
    for k, b in enumerate(result.baselines):
        trace = Trace(b.rule + ("" if b.verdict.stable else " (unstable)"), plots.baseline_colour(k))
        note = ""
        try:
            with np.errstate(all="ignore"):
                responses = simulate_scenarios(problem, list(b.gains), oversample=opts.oversample)
                poles, dt = closed_loop_poles(problem, list(b.gains), oversample=opts.oversample)
            ev = Evaluation(
                problem=problem,
                responses=responses,
                omega=np.empty(0),
                sensitivity=np.empty((len(problem.loops), 0)),
                poles=poles,
                dt=dt,
            )
        except (ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
            ev, note = None, f"not drawn: {exc}"
        out.append(
            Design(trace, tuple(b.gains), b.verdict.requirements, b.verdict.objective, b.verdict.stable, ev, note)
        )
    return out


def _gain_rows(problem: Problem, designs: list[Design], result: SynthesisResult) -> list[dict[str, Any]]:
    best = designs[0].objective
    rows = []
    for k, d in enumerate(designs):
        base = result.baselines[k - 1] if k else None
        improvement = None
        if k and math.isfinite(best) and math.isfinite(d.objective) and d.objective != 0:
            improvement = 100.0 * (d.objective - best) / abs(d.objective)
        rows.append(
            {
                "label": d.trace.label,
                "colour": d.trace.colour,
                "optimum": d.trace.optimum,
                "loops": [
                    {
                        "name": lp.name,
                        "kp": format_number(g.kp, 5),
                        "ki": format_number(g.ki, 5),
                        "kd": format_number(g.kd, 5),
                        "tf": format_number(g.tf, 3),
                    }
                    for lp, g in zip(problem.loops, d.gains)
                ],
                "objective": format_number(d.objective, 5),
                "improvement": format_number(improvement, 3) if improvement is not None else "–",
                # the optimum also answers for the nonlinear model (the baselines are checked on the linearization)
                "met": all(r.met for r in d.requirements if r.hard) and (k > 0 or nonlinear.model_met(result)),
                "stable": d.stable,
                "source": base.source if base else "synthesis (verified)",
                "notes": "; ".join(base.notes) if base else "",
            }
        )
    return rows


def _comparison(designs: list[Design]) -> dict[str, Any]:
    """Rows: requirement instances of the optimum; columns: designs; cells: measured value and pass/fail."""
    keys = [requirement_key(r) for r in designs[0].requirements]
    tables = [{requirement_key(r): r for r in d.requirements} for d in designs]
    rows = []
    for key, ref in zip(keys, designs[0].requirements):
        cells: list[dict[str, str | bool | None]] = []
        for table in tables:
            r = table.get(key)
            if r is None:
                cells.append({"value": "–", "met": None})
            else:
                cells.append({"value": format_number(r.requirement.to_display(r.measured)), "met": r.met})
        rows.append(
            {
                "name": ref.name,
                "loop": ref.loop or "all",
                "scenario": ref.scenario or "–",
                "limit": ref.requirement.describe_limit(),
                "cells": cells,
            }
        )
    return {"designs": [{"label": d.trace.label, "colour": d.trace.colour} for d in designs], "rows": rows}


# ---------------------------------------------------------------------- time responses
_R = TypeVar("_R", bound=Requirement)


def _limit_of(problem: Problem, cls: type[_R], loop: int, scenario: str | None) -> _R | None:
    for req in problem.requirements:
        applies = scenario is None or req.scenarios is None or scenario in req.scenarios
        if isinstance(req, cls) and loop in req.loop_indices(problem) and applies:
            return req
    return None


def _time_figures(
    problem: Problem, designs: list[Design], result: SynthesisResult, draw: Draw = draw_now
) -> list[dict[str, str]]:
    plant, report = problem.plant, result.nonlinear
    figures = []
    # an unstable baseline diverges and would only hide the others: its row in the tables says so
    drawn = [(d.trace, d.evaluation) for d in designs if d.evaluation is not None and d.stable]
    for sc in problem.scenarios:
        outputs = []
        for j in range(plant.noutputs):
            series = [Series(trace, ev.responses[sc.name].t, ev.responses[sc.name].y[j]) for trace, ev in drawn]
            series += nonlinear.output_series(report, sc.name, j)
            band = Band()
            loop = problem.loop_of_output(j)
            if sc.kind is ScenarioKind.REFERENCE and loop is not None and loop == sc.loop:
                os_req = _limit_of(problem, Overshoot, loop, sc.name)
                st_req = _limit_of(problem, SettlingTime, loop, sc.name)
                band = Band(
                    target=sc.size,
                    overshoot_limit=sc.size * (1 + os_req.limit) if os_req else None,
                    settling_band=abs(sc.size) * st_req.band if st_req else None,
                    settling_time=st_req.limit if st_req else None,
                )
            elif sc.disturbs_input:
                band = Band(target=0.0)
            outputs.append((_label(plant.output_names[j], plant.output_units[j]), series, band))
        actuators = []
        for i in problem.manipulated_inputs:
            series = [Series(trace, ev.responses[sc.name].t, ev.responses[sc.name].u[i]) for trace, ev in drawn]
            series += nonlinear.actuator_series(report, sc.name, i)
            limit = None
            for li, lp in enumerate(problem.loops):
                if lp.input == i:
                    req = _limit_of(problem, PeakControl, li, sc.name)
                    limit = req.limit if req else None
            actuators.append((_label(plant.input_names[i], plant.input_units[i]), series, limit))
        kind = {ScenarioKind.REFERENCE: "reference step", ScenarioKind.DISTURBANCE: "disturbance step"}.get(
            sc.kind, "load step"
        )
        where = (
            problem.loops[sc.loop_index()].name
            if sc.kind is ScenarioKind.REFERENCE
            else plant.input_names[sc.input_index()]
        )
        title = f"{sc.name}: {kind} of {format_number(sc.size)} on {where}"
        svg = draw(plots.plot_step_responses, title, outputs, actuators)
        figures.append({"title": title, "svg": svg, "note": nonlinear.scenario_note(report, sc.name)})
    return figures


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


# ---------------------------------------------------------------------- frequency domain
def _frequency(problem: Problem, designs: list[Design], omega: np.ndarray, draw: Draw = draw_now) -> dict[str, Any]:
    idx = np.unique(np.linspace(0, omega.size - 1, min(_FREQUENCY_PLOT_POINTS, omega.size)).astype(int))
    w = omega[idx]
    plant_fr = plant_response(problem)
    G = plant_fr(w)
    per_design = []
    for d in designs:
        with np.errstate(all="ignore"):
            per_design.append(loop_gains(problem, list(d.gains), w, plant_fr))
    sigma = None
    if len(problem.loops) > 1:
        with np.errstate(all="ignore"):
            so = output_sensitivity(G, controller_responses(problem, list(designs[0].gains), w), problem.pairing)
        sigma = (w, so.sigma_max)
    loops = []
    for i, lp in enumerate(problem.loops):
        curves = [LoopCurves(d.trace, w, L[i]) for d, L in zip(designs, per_design)]
        with np.errstate(all="ignore"):
            sens = [SensitivityCurves(c.trace, w, 1.0 / (1.0 + c.L), c.L / (1.0 + c.L)) for c in curves]
        ms = _limit_of(problem, SensitivityPeak, i, None)
        mt = _limit_of(problem, ComplementarySensitivityPeak, i, None)
        ms_limit = ms.limit if ms else None
        wc, pm, w180, gm = plots.crossings(w, curves[0].L)
        loops.append(
            {
                "name": lp.name,
                "bode": draw(plots.plot_loop_bode, f"loop {lp.name}: L(jω) with the other loops closed", curves),
                "nyquist": draw(plots.plot_nyquist, f"loop {lp.name}: Nyquist", curves, ms_limit),
                "sensitivity": draw(
                    plots.plot_sensitivities,
                    f"loop {lp.name}: |S| and |T|",
                    sens,
                    ms_limit,
                    mt.limit if mt else None,
                    sigma,
                ),
                "wc": format_number(wc),
                "pm": format_number(pm),
                "w180": format_number(w180),
                "gm_db": format_number(20 * math.log10(gm) if gm else None),
            }
        )
    return {
        "loops": loops,
        "mimo": sigma is not None,
        "plot_grid": f"{w.size} of the verifier's {omega.size} frequencies, "
        f"{format_number(float(omega[0]))} to {format_number(float(omega[-1]))} rad/s",
    }


# ---------------------------------------------------------------------- poles
def _poles(problem: Problem, designs: list[Design], draw: Draw = draw_now) -> dict[str, Any]:
    opt = designs[0].evaluation
    discrete = opt is not None and opt.dt is not None
    sets = [
        (d.trace, np.asarray(d.evaluation.poles))
        for d in designs
        if d.evaluation is not None and d.evaluation.poles is not None
    ]
    locus = None
    loop_loci: list[dict[str, str]] = []
    # each locus point is one eigenvalue problem of the closed loop: skip it for long delay chains
    small = opt is not None and opt.poles is not None and np.asarray(opt.poles).size <= _LOCUS_MAX_POLES
    if small:
        if len(problem.loops) == 1:
            branches = loop_locus(problem, designs[0].gains, 0, _LOCUS_FACTORS)
            locus = (_LOCUS_FACTORS, branches) if branches is not None else None
        else:
            optimum_poles = [(designs[0].trace, np.asarray(opt.poles))] if opt is not None else []
            for i, lp in enumerate(problem.loops):
                title = f"root locus of loop {lp.name}: its controller × k, the other loops at the optimum"
                # (each locus, a few dozen eigenvalue problems, is computed where its figure is drawn)
                svg = draw(_loop_locus_figure, problem, designs[0].gains, i, title, optimum_poles, discrete)
                loop_loci.append({"name": lp.name, "svg": svg})
    title = "closed-loop poles (z-plane)" if discrete else "closed-loop poles (s-plane)"
    poles = np.asarray(opt.poles) if opt is not None and opt.poles is not None else np.array([])
    radius = float(np.max(np.abs(poles))) if poles.size and discrete else None
    rate = float(-np.max(poles.real)) if poles.size and not discrete else None
    listed = sorted(poles, key=lambda p: -abs(p) if discrete else -p.real)[:12]
    return {
        "svg": draw(plots.plot_poles, title, sets, discrete=discrete, locus=locus),
        "discrete": discrete,
        "locus": locus is not None,
        "locus_skipped": not small,
        "loop_loci": loop_loci,
        "count": int(poles.size),
        "radius": format_number(radius, 6) if radius is not None else None,
        "rate": format_number(rate, 6) if rate is not None else None,
        "dominant": [_complex(p) for p in listed],
    }


def _loop_locus_figure(
    problem: Problem,
    gains: tuple[PIDGains, ...],
    loop: int,
    title: str,
    optimum_poles: list[tuple[Trace, np.ndarray]],
    discrete: bool,
) -> str:
    """One loop's root locus drawn over the optimum's poles; "" when the locus has no branches to draw."""
    branches = loop_locus(problem, gains, loop, _LOCUS_FACTORS)
    if branches is None:
        return ""
    return plots.plot_poles(title, optimum_poles, discrete=discrete, locus=(_LOCUS_FACTORS, branches))


def _complex(value: complex) -> str:
    value = complex(value)
    sign = "+" if value.imag >= 0 else "−"
    return f"{format_number(value.real, 6)} {sign} {format_number(abs(value.imag), 6)}j"


# ---------------------------------------------------------------------- plant
def _plant(problem: Problem, omega: np.ndarray, draw: Draw = draw_now) -> dict[str, Any]:
    plant = problem.plant
    w = np.logspace(math.log10(omega[0]), math.log10(omega[-1]), 400)
    G = plant.frequency_response(w)
    with np.errstate(all="ignore"):
        dc = np.asarray(plant.dc_gain(), dtype=float)
    poles = sorted(plant.poles(), key=lambda p: (abs(p), p.imag))
    return {
        "name": plant.name,
        "states": plant.nstates,
        "delay_model": plant.delay_model,
        "inputs": [
            {"name": n, "unit": u or "–", "delay": format_number(d)}
            for n, u, d in zip(plant.input_names, plant.input_units, plant.input_delay)
        ],
        "outputs": [
            {"name": n, "unit": u or "–", "delay": format_number(d)}
            for n, u, d in zip(plant.output_names, plant.output_units, plant.output_delay)
        ],
        "dc": [[format_number(v) for v in row] for row in dc],
        "input_names": list(plant.input_names),
        "output_names": list(plant.output_names),
        "poles": [_complex(p) for p in poles],
        "zeros": _zeros(problem),
        "pairing": [
            {"loop": lp.name, "output": plant.output_names[lp.output], "input": plant.input_names[lp.input]}
            for lp in problem.loops
        ],
        "bode": draw(
            plots.plot_plant_bode,
            "plant |G_ij(jω)| (continuous, exact delays)",
            w,
            G,
            plant.output_names,
            plant.input_names,
        ),
        "parameters": [
            {"name": n, "value": format_number(v, 6), "unit": u or "–"} for n, v, u in problem.plant_parameters
        ],
        "linearized": bool(problem.operating_point),
        "operating_point": [
            {"name": n, "value": format_number(v, 6), "unit": u or "–"} for n, v, u in problem.operating_point
        ],
        "allocation": [[format_number(v) for v in row] for row in problem.allocation]
        if problem.allocation is not None
        else None,
    }


def _zeros(problem: Problem) -> dict[str, Any] | None:
    """The transmission zeros of the paired plant, with the right-half-plane ones marked (None: not square)."""
    plant = problem.manipulated_plant()
    if plant.ninputs != plant.noutputs or plant.ninputs < 2:
        return None
    if plant.input_map is not None:
        return {"found": [], "rhp": [], "note": "not shown: the elements' own dead times do not factor out"}
    found = transmission_zeros(plant)
    return {
        "found": [_complex(z) for z in found.zeros],
        "rhp": [_complex(z) for z in found.right_half_plane],
        "note": "",
    }


# ---------------------------------------------------------------------- controllers
def _sum_terms(coefficients: tuple[float, ...], symbol: str, *, start: int = 0, negate: bool = False) -> str:
    parts = []
    for j, c in enumerate(coefficients[start:], start=start):
        if c == 0:
            continue
        c = -c if negate else c
        sign = "−" if c < 0 else "+"
        index = "k" if j == 0 else f"k−{j}"
        parts.append(f"{sign} {format_number(abs(c), 10)}·{symbol}<sub>{index}</sub>")
    return " ".join(parts)


def _controllers(result: SynthesisResult) -> dict[str, Any]:
    problem = result.problem
    recs = result.recurrences()
    loops = []
    for lp, g, rec in zip(problem.loops, result.gains, recs):
        terms = " ".join(
            t
            for t in (
                _sum_terms(rec.br, "r"),
                _sum_terms(rec.by, "y", negate=True),
                _sum_terms(rec.a, "u", start=1, negate=True),
            )
            if t
        )
        terms = terms.removeprefix("+ ")
        loops.append(
            {
                "name": lp.name,
                "structure": lp.structure.value,
                "kp": format_number(g.kp, 6),
                "ki": format_number(g.ki, 6),
                "kd": format_number(g.kd, 6),
                "tf": format_number(g.tf, 6),
                "ti": format_number(g.ti, 6),
                "td": format_number(g.td, 6),
                "b": format_number(g.b),
                "c": format_number(g.c),
                "equation": terms,
                "one_dof": rec.is_one_dof,
                "br": [format_number(v, 12) for v in rec.br],
                "by": [format_number(v, 12) for v in rec.by],
                "a": [format_number(v, 12) for v in rec.a],
            }
        )
    code = []
    try:
        exported = loops_from_result(result)
        sources = render_c(exported)
        code = [
            {"name": "Python (standard library only)", "text": render_python(exported)},
            {"name": f"C99 header {sources.header_name}", "text": sources.header},
            {"name": f"C99 source {sources.source_name}", "text": sources.source},
        ]
    except (ValueError, RuntimeError) as exc:
        code = [{"name": "no generated code", "text": str(exc)}]
    return {
        "loops": loops,
        "code": code,
        "dt": format_number(recs[0].dt, 6) if recs else "–",
        "continuous": problem.dt is None,
        "method": recs[0].method if recs else "–",
        "prewarp": format_number(problem.prewarp) if problem.prewarp is not None else None,
    }


# ---------------------------------------------------------------------- solver
def _solver(result: SynthesisResult, draw: Draw = draw_now) -> dict[str, Any]:
    s = result.solver
    return {
        "status": s.status,
        "iterations": s.iterations,
        "solve_time": format_number(s.solve_time_s, 3),
        "build_time": format_number(s.build_time_s, 3),
        "start_point": s.start_point,
        "starts_tried": list(s.starts_tried),
        "grid_rounds": s.grid_rounds,
        "conflicting": list(s.conflicting),
        "compromise": s.compromise,
        "elastic": s.elastic,
        "discrepancies": list(result.discrepancies),
        "history_svg": (
            draw(plots.plot_convergence, "convergence of the winning solve", s.history) if s.history else None
        ),
    }


def _robust(result: SynthesisResult) -> dict[str, Any] | None:
    """The per-model tables and the Monte Carlo summary of a robust design (None otherwise)."""
    rb = getattr(result, "robust", None)
    if rb is None:
        return None
    models = []
    for m in rb.models:
        failed = sorted({f"{r.name} [{r.loop}]" if r.loop else r.name for r in m.verdict.failed() if r.hard})
        models.append(
            {
                "label": m.label,
                "met": m.verdict.met,
                "failed": failed,
                "objective": format_number(m.verdict.objective, 6),
                "requirements": [requirement_row(r) for r in m.verdict.requirements],
            }
        )
    mc = rb.monte_carlo
    monte_carlo = None
    if mc is not None:
        monte_carlo = {
            "count": mc.count,
            "seed": mc.seed,
            "met": mc.met,
            "percent": format_number(100 * mc.fraction_met, 4),
            "worst": [
                {
                    "name": w.name,
                    "loop": w.loop or "all",
                    "scenario": w.scenario or "–",
                    "limit": format_number(w.limit_display),
                    "measured": format_number(w.measured_display),
                    "unit": w.unit,
                    "model": w.model,
                    "met": w.met,
                }
                for w in mc.worst
            ],
        }
    return {"objective": rb.objective, "models": models, "monte_carlo": monte_carlo}


# ---------------------------------------------------------------------- entry points
def report_context(result: SynthesisResult, *, meanwhile: Callable[[], object] | None = None) -> dict[str, Any]:
    """Everything the template shows, as plain strings, numbers, lists and inline SVG.

    ``meanwhile`` runs in this process while the figures are drawn (in worker processes, where there
    are cores).
    """
    problem = result.problem
    designs = _designs(result)
    optimum = designs[0].evaluation
    if optimum is None:
        raise ValueError("the report needs the evaluation of the optimum, found none")
    omega = np.asarray(optimum.omega)
    nonlinear_failed = nonlinear.failed_rows(result)
    failed = [
        requirement_row(r) for k, r in enumerate(result.verdict.requirements) if not r.met or k in nonlinear_failed
    ]
    draw = FigureQueue()
    context = {
        "title": f"pidsynth report: {problem.name}",
        "name": problem.name,
        "version": __version__,
        "status": result.status,
        "met": result.met,
        "failed": failed,
        "sections": SECTIONS,
        "objective": {"kind": problem.objective.kind.value, "value": format_number(result.verdict.objective, 6)},
        "requirements": [requirement_row(r) for r in result.verdict.requirements],
        "gain_rows": _gain_rows(problem, designs, result),
        "comparison": _comparison(designs),
        "not_drawn": [f"{d.trace.label}: {d.note}" for d in designs if d.note],
        "time_figures": _time_figures(problem, designs, result, draw),
        "nonlinear": nonlinear.nonlinear_context(result),
        "frequency": _frequency(problem, designs, omega, draw),
        "poles": _poles(problem, designs, draw),
        "headline": headline_context(result, optimum, draw),
        "gain_effects": draw.later(_gain_effects, problem, tuple(result.gains), optimum),
        "plant": _plant(problem, omega, draw),
        "interaction": interaction_context(problem, optimum),
        "controllers": _controllers(result),
        "solver": _solver(result, draw),
        "horizon": format_number(problem.horizon),
        "oversample": problem.verification.oversample,
        "robust": _robust(result),
    }

    def meanwhile_here() -> None:
        _template()  # (compiling the template, a tenth of a second, while the figures are drawn)
        if meanwhile is not None:
            meanwhile()

    filled = draw.fill(context, meanwhile=meanwhile_here)
    # (a loop whose locus could not be traced has no figure)
    filled["poles"]["loop_loci"] = [entry for entry in filled["poles"]["loop_loci"] if entry["svg"]]
    return filled


def _gain_effects(problem: Problem, gains: tuple[PIDGains, ...], optimum: Evaluation) -> dict[str, Any] | None:
    """The gain-effects table (ten re-verified designs: drawn beside the figures)."""
    return gain_effects_context(gain_effects(problem, gains, optimum))


@functools.cache
def _environment() -> jinja2.Environment:
    """The template environment, made once per process: compiling the template is a tenth of a second."""
    import jinja2

    return jinja2.Environment(
        loader=jinja2.PackageLoader("pidsynth.reports", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def _template() -> jinja2.Template:
    return _environment().get_template("report.html.j2")


def prepare_report() -> None:
    """A report's set-up ahead of it: matplotlib (:func:`pidsynth.reports.plots.prepare`) and the template.

    Worth doing where the process would otherwise wait, e.g. as the ``meanwhile`` of
    :func:`pidsynth.pipeline.run_spec`: the report's figures are drawn in worker processes, which
    then inherit both.
    """
    plots.prepare()
    _template()


def render_html(context: dict[str, Any]) -> str:
    """Fill the template with a :func:`report_context` (or one shaped like it)."""
    return _template().render(**context)


def render_report(result: SynthesisResult, *, meanwhile: Callable[[], object] | None = None) -> str:
    """The report of ``result`` as one self-contained HTML document.

    Parameters
    ----------
    result
        A verified synthesis result (:func:`pidsynth.pipeline.run_spec`).
    meanwhile
        Something to do in this process while the report's figures are drawn (e.g. writing the run's
        other files); its value is dropped.

    Returns
    -------
    str
        HTML5 text with inline CSS and SVG figures; it references no URL.
    """
    return render_html(report_context(result, meanwhile=meanwhile))


def write_report(
    result: SynthesisResult, out_dir: str | Path, *, meanwhile: Callable[[], object] | None = None
) -> Path:
    """Write ``out_dir/report.html`` atomically and return its path (``meanwhile`` as in :func:`render_report`)."""
    path = Path(out_dir) / "report.html"
    write_atomic(path, render_report(result, meanwhile=meanwhile))
    return path
