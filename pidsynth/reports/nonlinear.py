"""The nonlinear verification in the HTML report: dashed responses, a verdict column, the linear-range notes.

A design for a plant of kind ``model`` carries a
:class:`~pidsynth.verification.nonlinear.NonlinearReport`. The report shows
it in three places, all built here so that :mod:`pidsynth.reports.html` only
calls in:

* every time-response figure overlays the optimum's nonlinear response
  (dashed, in the optimum's colour, labelled ``optimum (nonlinear)``) on
  the linear one, outputs and actuator commands alike;
* the verdict table gets a column with the value measured on the nonlinear
  model (``linear only`` for the frequency-domain and pole rows);
* a scenario whose step left the linear range gets a note under its figure.

Everything is in deviation variables, as the linear figures are.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

from pidsynth.reports import plots
from pidsynth.reports.formatting import format_number
from pidsynth.reports.plots import LineStyle, Series, Trace

if TYPE_CHECKING:
    from pidsynth.synthesis.result import SynthesisResult
    from pidsynth.verification.nonlinear import NonlinearReport, NonlinearRow

__all__ = [
    "NONLINEAR_LABEL",
    "DashedTrace",
    "actuator_series",
    "failed_rows",
    "model_met",
    "nonlinear_context",
    "output_series",
    "scenario_note",
]

NONLINEAR_LABEL = "optimum (nonlinear)"


@dataclass(frozen=True)
class DashedTrace(Trace):
    """A design drawn dashed: the optimum's response on the nonlinear model."""

    @property
    def style(self) -> LineStyle:
        """The optimum's line keywords with a dash pattern, drawn over the linear curve."""
        # LineStyle names the keywords every trace has; matplotlib takes the dash pattern as one more
        return cast(LineStyle, {**super().style, "linestyle": "--", "zorder": 4})


_TRACE = DashedTrace(NONLINEAR_LABEL, plots.OPTIMUM_COLOUR, optimum=True)


def output_series(report: NonlinearReport | None, scenario: str, output: int) -> list[Series]:
    """The optimum's nonlinear response of one output in one scenario (nothing without a nonlinear model)."""
    if report is None or scenario not in report.evaluation.responses:
        return []
    response = report.evaluation.responses[scenario]
    return [Series(_TRACE, response.t, response.y[output])]


def actuator_series(report: NonlinearReport | None, scenario: str, input: int) -> list[Series]:
    """The optimum's nonlinear actuator command (its deviation from u0) in one scenario."""
    if report is None or scenario not in report.evaluation.responses:
        return []
    response = report.evaluation.responses[scenario]
    return [Series(_TRACE, response.t, response.u[input])]


def scenario_note(report: NonlinearReport | None, scenario: str) -> str:
    """Why the scenario's step left the linear range, as one sentence for its figure ("" when it did not)."""
    if report is None:
        return ""
    try:
        found = report.scenario(scenario)
    except KeyError:
        return ""
    return found.note[:1].upper() + found.note[1:] + "." if found.note else ""


def model_met(result: SynthesisResult) -> bool:
    """Every hard requirement met on the nonlinear model (True without one)."""
    return result.nonlinear is None or result.nonlinear.met


def failed_rows(result: SynthesisResult) -> set[int]:
    """Indices of the verdict rows that fail on the nonlinear model."""
    report = result.nonlinear
    if report is None:
        return set()
    return {k for k, row in enumerate(report.rows) if row.met is False}


def _cell(row: NonlinearRow) -> dict[str, Any]:
    if not row.applicable:
        return {"applicable": False, "measured": "linear only", "met": None, "detail": row.detail}
    return {
        "applicable": True,
        "measured": format_number(row.requirement.to_display(row.measured)),
        "met": bool(row.met),
        "detail": row.detail,
    }


def nonlinear_context(result: SynthesisResult) -> dict[str, Any] | None:
    """The template's view of the nonlinear verification (None without a nonlinear model).

    Returns
    -------
    dict or None
        ``met``, ``threshold`` (%), ``rows`` (one cell per verdict row, in its
        order: ``measured``, ``met``, ``applicable``, ``detail``),
        ``scenarios`` (``name``, ``left``, ``note``, ``deviation`` in %),
        ``loops`` (the deployed actuator ranges) and ``point`` (the operating point).
    """
    report = result.nonlinear
    if report is None:
        return None
    model, point = report.model, report.operating_point
    units = [u.text for u in model.input_units]
    return {
        "met": report.met,
        "threshold": format_number(100 * report.threshold),
        "rows": [_cell(row) for row in report.rows],
        "scenarios": [
            {
                "name": s.name,
                "left": s.left_linear_range,
                "note": s.note,
                "deviation": format_number(100 * s.deviation, 3),
            }
            for s in report.scenarios
        ],
        "loops": [
            {
                "name": lp.name,
                "input": loop.input_name,
                "low": format_number(point.inputs[lp.input] + loop.u_min),
                "high": format_number(point.inputs[lp.input] + loop.u_max),
                "unit": units[lp.input],
                "anti_windup": loop.anti_windup.value,
            }
            for lp, loop in zip(result.problem.loops, report.loops)
        ],
        "point": ", ".join(
            f"{name} = {format_number(value, 5)}{' ' + unit.text if unit.text else ''}"
            for names, values, unit_list in (
                (model.input_names, point.inputs, model.input_units),
                (model.output_names, point.outputs, model.output_units),
            )
            for name, value, unit in zip(names, values, unit_list)
        ),
    }
