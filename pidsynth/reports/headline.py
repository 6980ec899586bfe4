"""The report's headline: the verdict, the optimum against the best classical baseline, the few numbers that matter.

The best baseline (:func:`pidsynth.results.best_baseline`) is the classical rule a user would otherwise
have taken: the one with the lowest verified objective among those that meet every hard requirement, else
among the stable ones. Both
designs are measured by the verifier (:func:`pidsynth.verification.simulate.evaluate_design`) with
the requirement classes of the verdict, loop by loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pidsynth.constraints.base import Evaluation
from pidsynth.problem import ScenarioKind
from pidsynth.reports import plots
from pidsynth.reports.figures import Draw, draw_now
from pidsynth.reports.formatting import format_number
from pidsynth.reports.gain_effects import METRICS, loop_metrics
from pidsynth.reports.ticks import style_ticks
from pidsynth.results import best_baseline, worse_than_baseline
from pidsynth.synthesis.result import SynthesisResult
from pidsynth.verification.simulate import evaluate_design

__all__ = ["HEADLINE_METRICS", "headline_context"]

#: the metrics the headline shows per loop (names of :data:`pidsynth.reports.gain_effects.METRICS`)
HEADLINE_METRICS = ("overshoot", "settling time (2 %)", "phase margin", "gain margin", "Ms")
_COLUMNS = 3  # panels per row of the headline figure


@dataclass(frozen=True)
class _Panel:
    title: str
    label: str
    series: tuple[plots.Series, ...]
    target: float | None


def _panels(result: SynthesisResult, designs: list[tuple[plots.Trace, Evaluation]]) -> list[_Panel]:
    problem = result.problem
    plant = problem.plant
    out = []
    for sc in problem.scenarios:
        if sc.kind is ScenarioKind.REFERENCE:
            loop = problem.loops[sc.loop_index()]
            outputs = [(loop.output, sc.size)]
            kind = "step"
        else:
            # a disturbance: the outputs of every loop, which should return to their setpoints
            outputs = [(lp.output, 0.0) for lp in problem.loops]
            kind = "load step" if sc.kind is ScenarioKind.LOAD else "disturbance step"
        for j, target in outputs:
            unit = plant.output_units[j]
            series = tuple(
                plots.Series(trace, ev.responses[sc.name].t, ev.responses[sc.name].y[j]) for trace, ev in designs
            )
            label = f"{plant.output_names[j]} [{unit}]" if unit else plant.output_names[j]
            out.append(_Panel(f"{sc.name} ({kind}): {plant.output_names[j]}", label, series, target))
    return out


def _figure(title: str, panels: list[_Panel]) -> str:
    cols = len(panels) if len(panels) <= _COLUMNS + 1 else _COLUMNS
    rows = math.ceil(len(panels) / cols)
    fig, axes = plots.figure(rows, cols, width=10.5, height=2.3 * rows + 0.7)
    for k, ax in enumerate(axes.ravel()):
        if k >= len(panels):
            ax.set_visible(False)
            continue
        panel = panels[k]
        for s in panel.series:
            ax.plot(np.asarray(s.t), np.asarray(s.values, dtype=float), label=s.trace.label, **s.trace.style)
        if panel.target is not None:
            ax.axhline(panel.target, color="#444444", linestyle=":", linewidth=1.0)
        ax.set_title(panel.title, fontsize=8)
        ax.set_ylabel(panel.label, fontsize=8)
        ax.set_xlabel("time t [s]", fontsize=8)
        style_ticks(ax)
        if k == 0:
            ax.legend(fontsize=7, framealpha=0.85)
    return plots.to_svg(fig, title)


def headline_context(result: SynthesisResult, optimum: Evaluation, draw: Draw = draw_now) -> dict[str, Any]:
    """The template's view of the headline.

    Parameters
    ----------
    result
        The synthesis result (verdict, gains, baselines).
    optimum
        The optimum's verified evaluation.
    draw
        Draws the figure (:class:`~pidsynth.reports.figures.FigureQueue`: later, with the report's others).

    Returns
    -------
    dict
        ``baseline`` (the best rule's name, or None), ``objective`` (both, and the optimum's
        improvement in %), ``loops`` (the headline metrics of each loop, both designs) and ``svg``.
    """
    problem = result.problem
    best = best_baseline(result)
    designs: list[tuple[plots.Trace, Evaluation]] = [(plots.Trace("optimum", plots.OPTIMUM_COLOUR, True), optimum)]
    reference: Evaluation | None = None
    if best is not None:
        try:
            with np.errstate(all="ignore"):
                reference = evaluate_design(problem, list(best.gains))
            designs.append((plots.Trace(best.rule, plots.baseline_colour(result.baselines.index(best))), reference))
        except (ValueError, RuntimeError, np.linalg.LinAlgError):
            reference = None
    units = {name: requirement.unit for name, requirement in METRICS}
    loops = []
    for i, lp in enumerate(problem.loops):
        ours = loop_metrics(problem, optimum, i)
        theirs = loop_metrics(problem, reference, i) if reference is not None else {}
        loops.append(
            {
                "name": lp.name,
                "metrics": [
                    {
                        "name": f"{name} [{units[name]}]" if units[name] else name,
                        "optimum": format_number(ours[name], 4),
                        "baseline": format_number(theirs.get(name), 4) if name in theirs else "–",
                    }
                    for name in HEADLINE_METRICS
                    if name in ours
                ],
            }
        )
    ours_objective = result.verdict.objective
    theirs_objective = best.verdict.objective if best is not None else math.nan
    improvement = (
        100.0 * (theirs_objective - ours_objective) / abs(theirs_objective)
        if math.isfinite(theirs_objective) and theirs_objective != 0 and math.isfinite(ours_objective)
        else None
    )
    title = "the optimum's steps" + (f" against {best.rule}" if best is not None else "")
    return {
        "baseline": best.rule if best is not None else None,
        "baseline_met": bool(best.verdict.met) if best is not None else False,
        "objective": {
            "optimum": format_number(ours_objective, 5),
            "baseline": format_number(theirs_objective, 5) if best is not None else "–",
            "improvement": format_number(improvement, 3) if improvement is not None else None,
        },
        "loops": loops,
        "warning": worse_than_baseline(result),
        "svg": draw(_figure, title, _panels(result, designs)),
    }
